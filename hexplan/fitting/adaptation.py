"""What online adaptation buys: a planner under a wrong fixed model, under the ``adaptive`` belief, and
under the true model, on the same episode seeds; and what the adaptive belief costs when the model is right.

Three conditions, each one :class:`hexplan.Session` playing episodes ``0 .. n-1`` of one run seed in
order (the ``adaptive`` belief carries its posterior from one episode to the next, so a condition is
one sequential run, never chunks of a sweep):

- ``wrong``: the ``particle`` belief, ``model.predator.speed`` set to the wrong speed;
- ``adaptive``: the ``adaptive`` belief. With the same wrong model, but the planner plays each sampled
  state's own row of the belief's grid, so the model's speed only remains for what does not sample
  the belief: the condition is the same whatever the model's speed;
- ``true``: the ``particle`` belief with the world's own predator as the model.

Without a wrong speed the model is right, and ``adaptive`` against ``true`` is what adaptation costs.
Rows compare two conditions episode by episode (McNemar's exact test on the discordant pairs,
Holm's correction over the table). See docs/fitting.md ("Online adaptation").
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Sequence

CONDITIONS = ("wrong", "adaptive", "true")
#: The rows of the table: (label, first condition, second condition), the second minus the first.
COMPARISONS = (
    ("a wrong model costs", "true", "wrong"),
    ("adaptation recovers", "wrong", "adaptive"),
    ("adaptation against the truth", "true", "adaptive"),
)


def condition_settings(condition: str, wrong_speed: float | None) -> tuple[str, list[tuple[str, Any]]]:
    """The belief filter and the extra ``--set`` overrides of ``condition`` (``wrong_speed`` None: the model is right)."""
    if condition not in CONDITIONS:
        raise ValueError(f"condition must be one of {', '.join(CONDITIONS)}, not {condition!r}")
    if condition == "wrong" and wrong_speed is None:
        raise ValueError("the condition 'wrong' needs a wrong speed")
    wrong = [] if wrong_speed is None else [("model.predator.speed", float(wrong_speed))]
    return {"wrong": ("particle", wrong), "adaptive": ("adaptive", wrong), "true": ("particle", [])}[condition]


def play_condition(arena: str | Path, condition: str, planner: str, branches: int, episodes: int, seed: int,
                   wrong_speed: float | None, overrides: Sequence[tuple[str, Any]] = (),
                   on_episode: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Episodes ``0 .. episodes-1`` of ``condition`` (one session, in order); one small dict each:
    ``condition``, ``episode``, ``seed``, ``survived``, ``outcome`` and, from the adaptive belief, ``learned``."""
    from hexplan.agent import Session
    from hexplan.components import Budget

    belief, extra = condition_settings(condition, wrong_speed)
    out: list[dict[str, Any]] = []

    def keep(result: dict[str, Any]) -> None:
        row = {"condition": condition, "episode": result["episode"], "seed": result["seed"], "survived": result["survived"],
               "outcome": result["outcome"]}
        learned = (result.get("belief") or {}).get("learned")
        if learned is not None:
            row["learned"] = learned
        out.append(row)
        if on_episode is not None:
            on_episode(row)

    with Session(arena, planner, Budget(branches=int(branches)), filter=belief, overrides=[*overrides, *extra]) as session:
        session.play(seed, range(int(episodes)), on_episode=keep)
    return out


#: The largest records file read back (a record is ~300 bytes: far more episodes than anyone plays).
MAX_RECORDS_BYTES = 64 << 20


def read_records(path: Path) -> list[dict[str, Any]]:
    """The records of an earlier measurement's ``-o`` file (one JSON object a line); a line that is not
    one of them is an :class:`hexplan.errors.InputError` naming the file and line."""
    from hexplan.errors import InputError
    from hexplan.io import read_regular_file

    out = []
    for n, line in enumerate(read_regular_file(path, MAX_RECORDS_BYTES, "results file").decode("utf-8", "replace").splitlines(), 1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            if d["condition"] not in CONDITIONS or not isinstance(d["survived"], bool):
                raise ValueError
            int(d["episode"]), int(d["seed"])
        except (ValueError, KeyError, TypeError):
            raise InputError(f"{path}:{n}: not a record of hexplan bench adaptation") from None
        out.append(d)
    return out


def table(records: Sequence[dict[str, Any]], model_right: bool = False) -> dict[str, Any]:
    """Survival per condition and the paired comparisons of :data:`COMPARISONS` (on the episodes both
    conditions played), with McNemar's p and Holm's adjustment; the adaptive conditions' last posterior.
    ``model_right``: the model was the world's predator (no wrong speed), which names the comparison."""
    from hexplan.stats import holm, paired_proportions, wilson_interval

    by: dict[str, dict[int, dict[str, Any]]] = {}
    for r in records:
        by.setdefault(r["condition"], {})[int(r["episode"])] = r
    conditions = {}
    for c, rows in by.items():
        wins = sum(bool(r["survived"]) for r in rows.values())
        last = rows[max(rows)].get("learned")
        conditions[c] = {"episodes": len(rows), "survived": wins, "survival": wins / len(rows),
                         "interval": list(wilson_interval(wins, len(rows))), **({"learned": last} if last else {})}
    comparisons = []
    for label, first, second in COMPARISONS:
        if first not in by or second not in by:
            continue
        common = sorted(set(by[first]) & set(by[second]))
        seeds_differ = [e for e in common if by[first][e]["seed"] != by[second][e]["seed"]]
        if seeds_differ:
            raise ValueError(f"{first} and {second}: episode {seeds_differ[0]} was played on different seeds: not paired")
        pp = paired_proportions([bool(by[first][e]["survived"]) for e in common], [bool(by[second][e]["survived"]) for e in common])
        if model_right and (first, second) == ("true", "adaptive"):
            label = "what adaptation costs, the model right"
        comparisons.append({"comparison": label, "first": first, "second": second, **pp})
    for row, adjusted in zip(comparisons, holm([c["p"] for c in comparisons])):
        row["holm"] = adjusted
    return {"conditions": conditions, "comparisons": comparisons}


def markdown(result: dict[str, Any]) -> str:
    """The table of :func:`table` as Markdown."""
    lines = ["| condition | survival | 95% interval | learned speed | learned randomness |", "|---|---:|---|---|---|"]
    for c in CONDITIONS:
        r = result["conditions"].get(c)
        if r is None:
            continue
        learned = r.get("learned") or {}
        shown = [f"{learned[k]['mean']:.2f} [{learned[k]['interval'][0]:g}, {learned[k]['interval'][1]:g}]" if k in learned else ""
                 for k in ("speed", "randomness")]
        lines.append(f"| {c} | {r['survival']:.3f} ({r['survived']}/{r['episodes']}) | [{r['interval'][0]:.3f}, "
                     f"{r['interval'][1]:.3f}] | {shown[0]} | {shown[1]} |")
    lines += ["", "| comparison | second - first | 95% interval | only first / only second | McNemar p | Holm p |",
              "|---|---:|---|---:|---:|---:|"]
    for c in result["comparisons"]:
        lines.append(f"| {c['comparison']} ({c['second']} - {c['first']}) | {c['difference']:+.3f} | [{c['low']:+.3f}, "
                     f"{c['high']:+.3f}] | {c['only_first']} / {c['only_second']} | {c['p']:.3g} | {c['holm']:.3g} |")
    return "\n".join(lines)
