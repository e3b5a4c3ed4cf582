# yaml-language-server: $schema=../docs/arena.schema.json
# A large arena (radius 30: 2,791 cells) scattered with seeded random obstacles and a few solid blobs,
# for scaling: world precomputation and planning far beyond the paper's 331 cells.
name: large
description: Radius 30 (2,791 cells), blobs plus a seeded random fill to 12% obstacles that never splits the free cells.
rules: paper
layout: {radius: 30, spacing: 0.1097}
start: [-60, 0]
goal: [60, 0]
obstacles:
  - blob: {center: [-20, 8], radius: 3}
  - blob: {center: [4, -10], radius: 4, density: 0.7, seed: 11}
  - blob: {center: [26, 12], radius: 3}
  - random: {density: 0.12, seed: 2022, connected: true}
episode: {max_steps: 600}
