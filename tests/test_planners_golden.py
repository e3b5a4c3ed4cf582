"""Same seed, same game: digests of TLPPO's and POMCP's decisions and of both filters' beliefs.

Each case plays whole episodes through the agent loop (lockstep simulation, branch budgets, so no
clock is involved) and digests, per decision, the prey's cell, the decision, the branches run, the
planner's ``info`` and the exact bits of the belief's cell probabilities. The digests were recorded
with the planners and filters as they were before their kernels moved to :func:`hexplan.kernels.bind`
(dispatchers passed as arguments, compiled per process), so a match means the cached kernels play
exactly the same episodes: the same seeds give the same decisions and the same beliefs.

TLPPO's default ``prior`` became 3 after those were recorded (docs/planners.md, "Why TLPPO falls
short"): the recorded TLPPO cases set ``prior=0`` (the old default) and still match, so the old search
is unchanged; ``tlppo-particle-default`` (the new default) and ``tlppo-particle-reuse-commit`` were
recorded when the prior, ``reuse`` and ``commit`` were added.

Issue 8 (arenas users write) changed three things: a simulation that reaches the episode's end is
valued at ``rewards.timeout`` (a timeout is a failure), a planner takes the shortest path when no other
move can reach the goal in time, and TLPPO's value choice counts only options with at least half the
most visited one's visits (``min_share``, was a tenth). With ``min_share=0.1`` the TLPPO cases above
still match their old digests (``tlppo-particle-prior`` is the old default), so the first two changes
leave them alone; ``tlppo-particle-default`` was re-recorded for the new ``min_share``. Two cases did
change and were re-recorded: ``pomcp-particle`` (its 50-step horizon reaches the episode's end near
the end of an episode, where the timeout value now counts) and ``tlppo-occupancy-options`` (its
options rollouts run to the horizon). Both planners also gained ``patience`` (one step of the shortest
path after 20 unseen steps without progress) and ``horizon_value`` (a horizon short of the episode's
end worth the free run to the goal): the POMCP cases set ``horizon_value=zero`` and ``patience=0`` and
match the digests above (``pomcp-occupancy-fast`` its digest from before issue 8), and
``pomcp-particle-default`` records the new default. ``pomcp-particle`` was recorded again when the
deadline rule moved one step earlier (a step away with one step of slack had made the goal
unreachable): it is the one case whose episode runs into the deadline. TLPPO's ``detour_margin``
(default 1) came last: the TLPPO cases set it to 0 and still match, and ``tlppo-particle-default``
was recorded again. Then TLPPO's root gained the shortest path's own arm (``shortest_path_arm``, the
goal as one more option, the fallback a detour must beat): the TLPPO cases set it off and match, and
``tlppo-particle-default`` was recorded again.

Issue 9 made ``cellworld-2022`` the lab's 2022 simulator rule for rule (the predator's turn, its
destination pool, the LPPO set): the two ``cellworld-2022`` cases set ``LEGACY_CELLWORLD``, the rules
that preset had before, and match their old digests. ``tlppo-lab-2022`` and ``pomcp-lab-2022`` record
the lab's planners and belief (their ``lab-2022`` profiles) under the new preset.

Issue 14 gave the particle filter the predator's table turns (``plugins.particle.step: table``, the
default where the predator has a table: the paper's sub-step form): the same distribution, another
random stream (tests/test_filters_table.py). The ``paper`` particle cases above set
``plugins.particle.step=kernel`` and match their old digests, so the borrowed views and per-cell masks
of the batch loop changed nothing; ``tlppo-particle-table`` and ``pomcp-particle-table`` record the
new default. ``tlppo-particle-rejuvenate`` (its legacy rules are the sub-step form) sets the kernel step
too; the other ``cellworld-2022`` cases have no table (the turn form) and are unchanged as they are.
``tlppo-particle-table`` was recorded again with the shortest path's arm (both changes came in the
same stop, on separate branches; ``tlppo-particle-default`` is the arm under the kernel step).

Issue 20 changed TLPPO's defaults (no detour margin, ``prior`` 1, ``reuse`` 0.7 reset at sightings and
capped at 100 branches, the arm a choice until another option has 30 branches): the two cases of
the old defaults, and every other TLPPO case recorded before, set the keys they left to them
(``TLPPO_BEFORE_ISSUE_20``) and match their digests, and
``tlppo-particle-evidence`` and ``tlppo-particle-evidence-table`` record the new ones. The profile
``fixed-margin`` (those old defaults by name) plays ``tlppo-particle-default``'s digest.

Issue 20's fifth look added ``tree_depth`` (0 is the tree as before: every digest above matches);
``tlppo-particle-flat`` records the flat search, ``tree_depth: 1``. Its sixth look made the flat search
the default: every other TLPPO case sets ``tree_depth=0`` (``TREE_BEFORE_SIXTH_LOOK``) and matches its
digest, the profiles ``fixed-margin`` and ``lab-2022`` set it themselves, and ``tlppo-particle-flat``
(whose key is now the default's) and ``tlppo-particle-flat-kernel`` (the kernel step) record the new
default.

A change that means to alter what the planners, filters, predator or world compute will change these
digests: check that it should, then print the new ones with ``python tests/test_planners_golden.py``.
"""

from __future__ import annotations

import hashlib
import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hexplan.arena.presets import LEGACY_CELLWORLD

# 13 x 13 cells around a radius-6 hex with a few clusters: small enough for fast episodes, cluttered
# enough that the prey loses and regains sight of the predator
ARENA = """
    name: golden
    rules: {rules}
    layout: {{radius: 6}}
    start: [-12, 0]
    goal: [12, 0]
    obstacles:
      - blob: {{center: [-4, 2], radius: 1}}
      - line: [[0, -4], [2, -6]]
      - blob: {{center: [4, 2], radius: 1}}
      - line: [[1, 3], [2, 4]]
"""

# TLPPO's defaults until issue 20 (the cases recorded with them set them)
TLPPO_BEFORE_ISSUE_20 = ("plugins.tlppo.detour_margin=1", "plugins.tlppo.prior=3", "plugins.tlppo.reuse=0", "plugins.tlppo.reuse_reset=never",
                         "plugins.tlppo.reuse_cap=0", "plugins.tlppo.arm_until=0")


# TLPPO's tree until issue 20's sixth look made the search flat (every case recorded before it sets it)
TREE_BEFORE_SIXTH_LOOK = ("plugins.tlppo.tree_depth=0",)


def _before_issue_20(sets: tuple) -> tuple:
    """``sets`` with TLPPO's keys it leaves to the defaults pinned to their values before issue 20."""
    given = {kv.split("=", 1)[0] for kv in sets}
    return tuple(kv for kv in TLPPO_BEFORE_ISSUE_20 if kv.split("=", 1)[0] not in given) + tuple(sets)


# name: (rules, planner, filter, overrides, episodes, branches)
CASES = {
    "tlppo-particle": ("paper", "tlppo", "particle", ("plugins.particle.step=kernel", "plugins.tlppo.prior=0", "plugins.tlppo.min_share=0.1", "plugins.tlppo.detour_margin=0", "plugins.tlppo.shortest_path_arm=false"), 2, 100),
    "tlppo-particle-prior": ("paper", "tlppo", "particle", ("plugins.particle.step=kernel", "plugins.tlppo.min_share=0.1", "plugins.tlppo.detour_margin=0", "plugins.tlppo.shortest_path_arm=false",), 2, 100),
    "tlppo-particle-default": ("paper", "tlppo", "particle", ("plugins.particle.step=kernel",), 2, 100),
    "tlppo-particle-evidence": ("paper", "tlppo", "particle", ("plugins.particle.step=kernel",), 2, 100),
    "tlppo-particle-fixed-margin": ("paper", "tlppo", "particle", ("plugins.particle.step=kernel", "plugins.tlppo.profile=fixed-margin"), 2, 100),
    "tlppo-particle-reuse-commit": ("paper", "tlppo", "particle", ("plugins.particle.step=kernel", "plugins.tlppo.reuse=0.5", "plugins.tlppo.commit=1",
                                                                   "plugins.tlppo.min_share=0.1", "plugins.tlppo.detour_margin=0", "plugins.tlppo.shortest_path_arm=false"), 2, 100),
    "pomcp-particle": ("paper", "pomcp", "particle", ("plugins.particle.step=kernel", "plugins.pomcp.horizon_value=zero", "plugins.pomcp.patience=0"), 2, 100),
    "pomcp-particle-default": ("paper", "pomcp", "particle", ("plugins.particle.step=kernel",), 2, 100),
    "tlppo-occupancy-options": ("cellworld-2022", "tlppo", "occupancy", ("plugins.tlppo.rollout=options", "plugins.tlppo.prior=0",
                                                                          "plugins.tlppo.min_share=0.1", "plugins.tlppo.detour_margin=0", "plugins.tlppo.shortest_path_arm=false",
                                                                          *LEGACY_CELLWORLD), 1, 120),
    "tlppo-particle-rejuvenate": ("cellworld-2022", "tlppo", "particle",
                                  ("plugins.particle.step=kernel", "plugins.tlppo.choose=visits", "plugins.particle.rejuvenate=0.1", "plugins.tlppo.prior=0",
                                   "plugins.tlppo.detour_margin=0", "plugins.tlppo.shortest_path_arm=false", *LEGACY_CELLWORLD), 1, 80),
    "pomcp-occupancy-sampled": ("paper", "pomcp", "occupancy",
                                ("plugins.pomcp.rollout=goal", "predator.speed=1.5", "predator.randomness=0.2",
                                 "plugins.occupancy.exact=false"), 3, 100),
    "pomcp-occupancy-fast": ("paper", "pomcp", "occupancy", ("predator.speed=1.5", "predator.randomness=0.2",
                                                              "plugins.pomcp.horizon_value=zero", "plugins.pomcp.patience=0"), 3, 100),
    # issue 14: the particle filter's default table turns (the cases above keep its kernel step)
    "tlppo-particle-table": ("paper", "tlppo", "particle", (), 2, 100),
    "tlppo-particle-evidence-table": ("paper", "tlppo", "particle", (), 2, 100),
    # issue 20, fifth look: the flat search, a declared variant (the default's tree is unchanged)
    "tlppo-particle-flat": ("paper", "tlppo", "particle", ("plugins.tlppo.tree_depth=1",), 2, 100),
    # issue 20, sixth look: the flat search is the default (the case above is it, with the table step)
    "tlppo-particle-flat-kernel": ("paper", "tlppo", "particle", ("plugins.particle.step=kernel",), 2, 100),
    "pomcp-particle-table": ("paper", "pomcp", "particle", (), 2, 100),
    # issue 9: the lab's 2022 planners and belief under the lab's rules
    "tlppo-lab-2022": ("cellworld-2022", "tlppo", "particle", ("plugins.tlppo.profile=lab-2022",
                                                              "plugins.particle.profile=lab-2022"), 2, 100),
    "pomcp-lab-2022": ("cellworld-2022", "pomcp", "particle", ("plugins.pomcp.profile=lab-2022",
                                                              "plugins.particle.profile=lab-2022"), 2, 100),
}
# every TLPPO case recorded before issue 20 plays that search's defaults (the lab's profile sets its own)
_NEW_OR_OWN = ("evidence", "fixed-margin", "lab-2022", "flat")
CASES = {name: (*c[:3], _before_issue_20(c[3]) if c[1] == "tlppo" and not any(k in name for k in _NEW_OR_OWN) else c[3], *c[4:])
         for name, c in CASES.items()}


def _plays_the_tree(name: str, case: tuple) -> bool:
    """Whether a case recorded before the sixth look needs ``tree_depth=0`` set (not the flat cases,
    nor a profile's: those set it themselves, and their digests check that they do)."""
    return case[1] == "tlppo" and "flat" not in name and not any(kv.startswith("plugins.tlppo.profile=") for kv in case[3])


CASES = {name: (*c[:3], TREE_BEFORE_SIXTH_LOOK + c[3] if _plays_the_tree(name, c) else c[3], *c[4:]) for name, c in CASES.items()}

GOLDEN = {
    "tlppo-particle": "2605cbb17d6aaff82b25d689",
    "tlppo-particle-prior": "79e9c3eb81bb0a09cd5a5e6e",
    "tlppo-particle-default": "1da616ed7c09ac81876fb032",
    "tlppo-particle-evidence": "d7eb93f5360b860664b2d595",
    "tlppo-particle-fixed-margin": "1da616ed7c09ac81876fb032",  # tlppo-particle-default's: the profile is those defaults
    "tlppo-particle-reuse-commit": "a377fdc2c41e22bea14b8f11",
    "pomcp-particle": "5878187e67e2f4740468af41",
    "pomcp-particle-default": "e2a8b2845a57f1fa5d612642",
    "tlppo-occupancy-options": "6e82cc3d0b259997c7b3d280",
    "tlppo-particle-rejuvenate": "64164f1dce84f3d92a388d2e",
    "pomcp-occupancy-sampled": "ad72842bc312cbe5e09522a3",
    "pomcp-occupancy-fast": "c32b601d8dca61fa70b0a6b1",
    "tlppo-particle-table": "91884f58c50a8cede5a72c7c",
    "tlppo-particle-evidence-table": "cec613f3efa4dc2700f52412",
    "tlppo-particle-flat": "a416267f7a15e2f084cd9087",  # the default since the sixth look
    "tlppo-particle-flat-kernel": "92db2cbf8a048a846b6b0eaf",
    "pomcp-particle-table": "d385f76662735669edaf00b4",
    "tlppo-lab-2022": "d3e00580c9fca3cb186b7b47",
    "pomcp-lab-2022": "03b9ed943ec2ee74021eebe0",
}


class _Digest:
    """An episode log that digests what the planner decided and what the filter believed."""

    def __init__(self, belief):
        self.belief = belief
        self.hash = hashlib.sha256()
        self.decisions = 0

    def write(self, record):
        if record.get("type") != "step":
            if record.get("type") == "end":
                self.hash.update(json.dumps([record["outcome"], record["steps"]]).encode())
            return
        self.decisions += 1
        p = np.ascontiguousarray(self.belief.probabilities(), dtype=np.float64)
        self.hash.update(json.dumps([record["step"], record["prey"], record["decision"], record["branches"],
                                     record.get("info", {})], sort_keys=True, default=float).encode())
        self.hash.update(p.tobytes())

    def close(self):
        pass


def play(case: str, folder: Path, seed: int = 7) -> tuple[str, int]:
    """The digest of ``case``'s episodes and how many decisions they took."""
    from hexplan.agent import Agent, Session
    from hexplan.arena import load_arena, parse_overrides

    rules, planner, filter_name, sets, episodes, branches = CASES[case]
    path = folder / f"{case}.yaml"
    path.write_text(textwrap.dedent(ARENA.format(rules=rules)))
    overrides = parse_overrides(list(sets))
    session = Session(load_arena(path, overrides), planner, branches, filter=filter_name, overrides=overrides)
    log = _Digest(session.belief)
    agent = Agent(session.problem, session.planner, session.belief, session.transport, session.budget, log)
    for index in range(episodes):
        agent.run_episode(index, seed)
    session.close()
    return log.hash.hexdigest()[:24], log.decisions


@pytest.mark.parametrize("case", sorted(CASES))
def test_same_seed_same_decisions_and_beliefs(tmp_path, case):
    digest, decisions = play(case, tmp_path)
    assert decisions > 10  # whole episodes were played, not a first decision alone
    assert digest == GOLDEN[case], f"{case}: the planner's decisions or the filter's beliefs changed"


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        for name in sorted(CASES) if len(sys.argv) < 2 else sys.argv[1:]:
            digest, decisions = play(name, Path(tmp))
            print(f"    {name!r}: {digest!r},  # {decisions} decisions")
