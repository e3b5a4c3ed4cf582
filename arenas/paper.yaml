# yaml-language-server: $schema=../docs/arena.schema.json
# The cluttered arena with every rule spelled out as the paper describes the task (the `paper` preset's
# values, written out): a reference for what each key means. Delete any key to get the same value.
name: paper
description: The cluttered arena under the paper's rules, every key written out.
extends: cluttered.yaml
rules: paper
visibility:
  tiles: exact            # pointy-top hexagons that tile the arena
  touch: blocks           # a sight line through a tile's vertex or along its edge is blocked
  tile_scale: 1.0
paths:
  tie: euclidean          # equal next hops: the one nearest the destination in straight line
lppo:
  centrality: truncated   # the lab's power iteration ...
  depth: 3                # ... of 3 steps
  product: absolute
  select: top-k           # at least k cells, ties kept
  k: 33                   # 10% of 331
  endpoints: true         # start and goal are LPPOs too
  options: unblocked      # a cell branches to the LPPOs its shortest path reaches first
predator:
  plugin: reactive
  destinations: hidden    # wanders to cells it cannot see (the paper's Algorithm 1)
  candidates: free
  speed: 0.4              # cells per prey step (the paper gives none; the lab's 2022 value)
  randomness: 0.0
  spawn:
    rule: hidden-far-third  # hidden from the entrance, in the third of the arena furthest from it
prey:
  speed_mps: 0.76         # a mouse's speed in real time
capture:
  rule: radius
  radius: 2.5             # in cell spacings: the paper's "within 2.5 cells"
  line_of_sight: true
rewards: {step: -0.1, discount: 0.99, capture: -10.0, goal: 10.0}
episode:
  max_steps: 150
