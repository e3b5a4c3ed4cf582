# yaml-language-server: $schema=../docs/arena.schema.json
# A cluttered arena in the spirit of the paper's experimental layout: 36 obstacle cells in a few
# clusters between the entrance and the goal, so that the prey can break line of sight but no
# single corridor is forced. Designed for hexplan; it is not one of the lab's worlds.
name: cluttered
description: Radius 10, 36 obstacle cells in seven clusters between gate and goal; sets clusters (default), sparse, walls.
rules: paper
layout: {radius: 10, spacing: 0.1097}
start: [-20, 0]
goal: [20, 0]
obstacles: clusters
obstacle_sets:
  clusters:
    - blob: {center: [-9, 3], radius: 1}          # 7 cells, north of the gate's axis
    - line: [[-7, -3], [-3, -7]]                  # 5 cells, a diagonal bar to the south-west
    - blob: {center: [-1, -1], radius: 1}         # 7 cells, the centre
    - line: [[0, 4], [3, 7]]                      # 4 cells, north of the centre
    - blob: {center: [7, 3], radius: 1}           # 7 cells, north-east
    - line: [[6, -4], [10, -4]]                   # 3 cells, south-east
    - line: [[12, 0], [14, -2]]                   # 3 cells, a screen in front of the goal
  sparse:
    # The clusters without the three nearest the goal: cover only in the first half.
    - set: clusters
    - clear:
        - blob: {center: [7, 3], radius: 1}
        - line: [[6, -4], [10, -4]]
        - line: [[12, 0], [14, -2]]
  walls:
    # Two long screens across the middle, with a gap between them on the axis.
    - line: [[-4, 10], [-2, 2]]
    - line: [[-2, -2], [-4, -10]]
    - line: [[6, 8], [8, 2]]
    - line: [[8, -2], [6, -8]]
