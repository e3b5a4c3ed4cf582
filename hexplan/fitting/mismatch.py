"""What a wrong model of the predator costs: the planners against a world whose predator is not their model.

:func:`mismatch_spec` is a sweep whose variants each set one key of the planners' model
(``model.predator.*``) away from the world's, beside ``truth`` (the model is the world's). Every variant
plays the same episode seeds (common random numbers), so :func:`mismatch_table` compares each with
``truth`` episode by episode: the survival difference, and McNemar's exact test on the discordant
pairs, with Holm's correction over the table's tests.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

from hexplan.arena import load_arena
from hexplan.components import Budget
from hexplan.stats import holm, mcnemar_exact
from hexplan.sweep import SweepSpec, Variant


@dataclass(frozen=True)
class ModelError:
    """One way the model may be wrong: a name, and the ``model.predator`` keys it sets."""

    name: str
    keys: tuple[tuple[str, str], ...]


def model_errors(arena_path: str | Path, overrides: Sequence[tuple[str, Any]] = ()) -> list[ModelError]:
    """The errors the bench plays on this arena's predator: its speed halved and doubled, its randomness
    none and tripled (0.3 when it is 0), the other destination rule, the other targeting and the other
    spawn rule."""
    p = load_arena(arena_path, overrides).predator
    other = {"hidden": "visible", "visible": "hidden", "step": "turn", "turn": "step",
             "hidden-far-third": "cellworld", "cellworld": "hidden-far-third", "cells": "hidden-far-third"}
    noisy = min(1.0, round(3 * p.randomness, 3)) if p.randomness > 0 else 0.3
    errors = [
        ModelError("speed x0.5", (("model.predator.speed", str(round(p.speed / 2, 4))),
                                  ("model.predator.exploration_speed", str(round(p.exploration_speed / 2, 4))),
                                  ("model.predator.pursuit_speed", str(round(p.pursuit_speed / 2, 4))))),
        ModelError("speed x2", (("model.predator.speed", str(round(p.speed * 2, 4))),
                                ("model.predator.exploration_speed", str(round(p.exploration_speed * 2, 4))),
                                ("model.predator.pursuit_speed", str(round(p.pursuit_speed * 2, 4))))),
        ModelError(f"randomness {noisy}", (("model.predator.randomness", str(noisy)),)),
        ModelError(f"destinations {other[p.destinations]}", (("model.predator.destinations", other[p.destinations]),)),
        ModelError(f"targeting {other[p.targeting]}", (("model.predator.targeting", other[p.targeting]),)),
        ModelError(f"spawn {other[p.spawn.rule]}", (("model.predator.spawn.rule", other[p.spawn.rule]),)),
    ]
    if p.randomness > 0:
        errors.insert(2, ModelError("randomness 0", (("model.predator.randomness", "0"),)))
    return errors


def mismatch_spec(arena_path: str | Path, planners: Sequence[str], budgets: Sequence[Budget], episodes: int, seed: int = 0,
                  overrides: Sequence[tuple[str, str]] = (), filter: str = "particle") -> SweepSpec:
    """The sweep: ``truth`` and one variant per :func:`model_errors`, on common seeds."""
    variants = [Variant("truth")] + [Variant(e.name, e.keys) for e in model_errors(arena_path, overrides)]
    return SweepSpec(str(arena_path), tuple(planners), tuple(budgets), episodes, seed, tuple(variants),
                     tuple(overrides), filter=filter, common_seeds=True)


def mismatch_table(episodes: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (planner, budget, model error): survival under the error and under ``truth`` on the
    same seeds, their difference, the discordant pairs, McNemar's p and Holm's adjusted p."""
    by: dict[tuple[str, Any, str], dict[int, bool]] = {}
    for r in episodes:
        key = (r["planner"], r.get("budget_branches"), r.get("variant") or "")
        by.setdefault(key, {})[int(r["episode"])] = bool(r["survived"])
    rows = []
    for (planner, budget, variant), outcome in sorted(by.items(), key=lambda kv: (kv[0][0], kv[0][1] or 0, kv[0][2])):
        if variant == "truth":
            continue
        truth = by.get((planner, budget, "truth"), {})
        common = sorted(set(truth) & set(outcome))
        if not common:
            continue
        wrong = sum(outcome[i] for i in common)
        right = sum(truth[i] for i in common)
        only_truth = sum(truth[i] and not outcome[i] for i in common)
        only_wrong = sum(outcome[i] and not truth[i] for i in common)
        rows.append({"planner": planner, "budget": budget, "error": variant, "episodes": len(common),
                     "survival": wrong / len(common), "survival_truth": right / len(common),
                     "difference": (wrong - right) / len(common), "only_truth": only_truth, "only_error": only_wrong,
                     "p": mcnemar_exact(only_truth, only_wrong)})
    for row, adj in zip(rows, holm([r["p"] for r in rows])):
        row["p_holm"] = adj
    return rows


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    lines = ["| planner | branches | model error | n | survival | under the true model | difference | only true / only wrong | McNemar p | Holm p |",
             "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['planner']} | {r['budget']} | {r['error']} | {r['episodes']} | {r['survival']:.3f} | "
                     f"{r['survival_truth']:.3f} | {r['difference']:+.3f} | {r['only_truth']} / {r['only_error']} | "
                     f"{r['p']:.3g} | {r['p_holm']:.3g} |")
    return "\n".join(lines)
