# yaml-language-server: $schema=../docs/arena.schema.json
# An open field: the paper's 331-cell hexagon with no obstacles. Nothing to hide behind, so the prey
# is seen from anywhere: a baseline where strategic planning should matter least.
name: open
description: Open field, radius 10 (331 cells), no obstacles; entrance west, goal east.
rules: paper
layout:
  radius: 10        # cells from the centre to a corner: 3R(R+1)+1 = 331 cells
  spacing: 0.1097   # metres between neighbouring cell centres (the real arena)
start: [-20, 0]     # the west corner, cell 0 (the entrance gate)
goal: [20, 0]       # the east corner, cell 330
