"""The small arena the filter and predator-transition tests share (radius 5, a few obstacle clusters)."""

from __future__ import annotations

import textwrap

from hexplan.arena import load_arena, parse_overrides
from hexplan.assemble import make_problem

OBSTACLES = [20, 21, 30, 31, 32, 45, 46, 58, 59, 60, 70]

#: Rule sets that exercise every branch of the reactive predator's turn.
RULES = [
    ("rules=paper",),  # speed 0.4, hidden destinations, radius-2.5 capture with line of sight
    ("rules=cellworld-2022",),  # visible destinations, randomness 0.1, same-cell capture
    ("predator.speed=1.5", "predator.randomness=0.2"),  # one or two sub-steps, random moves
    ("predator.speed=2", "predator.destinations=visible", "capture.rule=same-cell"),  # always two sub-steps
]


def problem_for(tmp_path, *sets):
    """The problem of the small arena with ``--set``-style overrides ``sets``."""
    path = tmp_path / "arena.yaml"
    path.write_text(textwrap.dedent(f"""
        name: small
        layout: {{radius: 5}}
        obstacles: {OBSTACLES}
    """))
    return make_problem(load_arena(path, parse_overrides(sets)))
