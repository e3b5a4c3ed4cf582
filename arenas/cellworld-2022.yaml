# yaml-language-server: $schema=../docs/arena.schema.json
# The cluttered arena under the lab's 2022 simulator's rules (the `cellworld-2022` preset): the
# predator wanders to cells it can see, advances with probability 0.4 per prey step, moves at random
# one time in ten, and catches the prey only in the same cell.
name: cellworld-2022
description: The cluttered arena under the lab's 2022 simulation rules.
extends: cluttered.yaml
rules: cellworld-2022
