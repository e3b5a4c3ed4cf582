# yaml-language-server: $schema=../docs/arena.schema.json
# A maze-like arena: three zigzag walls, alternately from the south and the north edge, force the prey
# through a long winding corridor where the predator can cut corners. A second set of concentric
# rings with gaps shows the ring primitive and clear.
name: maze
description: Radius 10, three alternating walls (zigzag, default) or concentric rings with gaps (rings).
rules: paper
layout: {radius: 10}
obstacles: zigzag
obstacle_sets:
  zigzag:
    - line: [[-10, -10], [-10, 6]]   # from the south edge, open in the north
    - line: [[-2, 10], [-2, -6]]     # from the north edge, open in the south
    - line: [[6, -10], [6, 6]]       # from the south edge, open in the north
  rings:
    - ring: {center: [0, 0], radius: 3}
    - ring: {center: [0, 0], radius: 6}
    - clear:
        - [6, 0]                     # ring 3: a gap to the east
        - [-12, 0]                   # ring 6: a gap to the west
        - blob: {center: [0, 0], radius: 0}
    - blob: {center: [0, 0], radius: 1}   # a pillar in the middle
