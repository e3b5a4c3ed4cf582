# Every documented figure and table: where the docs show it, the commands that give it, its results
# file and its game digest (hexplan/reproduce.py). `hexplan reproduce --check` recomputes each
# current figure's digest under today's code (no episode played) and fails naming every stale one;
# `hexplan reproduce NAME` reruns a figure's commands (sweeps resume from their file) and records its
# digest again. Commands run in a folder holding the arenas below (made there when missing).
#
# status: current  the digest must match today's code, and the doc section shows it (its stamp line)
#         history  numbers of an older commit, kept as history; the doc section says so
#         pending  being regenerated (issue 19, item 2: the clocked worlds); stamp it once done:
#                  hexplan reproduce NAME --stamp

arenas:
  21_05.yaml:
    command: hexplan import cellworld {reference}/cellworld_data --world 21_05 -o {out}
  cluttered.yaml:
    path: arenas/cluttered.yaml
  bench-021-walls.yaml:
    path: docs/results/bench-021-walls.yaml

figures:
  planners-21_05-survival:
    status: current
    digest: 327548bd4d0d7dfd
    doc: docs/planners.md
    section: Survival on the lab's 21_05 world
    seeds: sweep seed 0 (the settings were tuned on run seed 1)
    commands:
      - hexplan sweep 21_05.yaml -p tlppo,shortest-path,pomcp -b 100 -n 300 --seed 0 --variant paper:rules=paper --variant lab:rules=cellworld-2022 -x local -w 0 -o planners-21_05.jsonl
      - hexplan sweep 21_05.yaml -p tlppo -b 100 -n 300 --seed 0 --variant paper-prior0:rules=paper,plugins.tlppo.prior=0 --variant lab-prior0:rules=cellworld-2022,plugins.tlppo.prior=0 -x local -w 0 -o planners-21_05.jsonl
    results: docs/results/planners-21_05.jsonl.gz

  rl-21_05-baselines:
    status: current
    digest: 0dd84350e841285f
    doc: docs/rl.md
    section: A training recipe and a measured answer
    seeds: run seed 2026, episodes 0-199 (the PPO evaluation episodes)
    commands:
      - hexplan run 21_05.yaml --planner shortest-path --budget 100 -n 200 --seed 2026 --set rules=paper
      - hexplan run 21_05.yaml --planner tlppo --budget 100 -n 200 --seed 2026 --set rules=paper
      - hexplan run 21_05.yaml --planner shortest-path --budget 100 -n 200 --seed 2026 --set rules=cellworld-2022
      - hexplan run 21_05.yaml --planner tlppo --budget 100 -n 200 --seed 2026 --set rules=cellworld-2022
    results: docs/results/rl-21_05-baselines.json

  rl-21_05-ppo:
    status: history
    commit: 1298b04
    doc: docs/rl.md
    section: A training recipe and a measured answer
    digestible: false
    note: trained by docs/scripts/rl_train.py (torch, 12 minutes per preset); the replays are hexplan run --planner policy
    commands:
      - python docs/scripts/rl_train.py 21_05.yaml --rules paper --minutes 12 --eval-every 50000 --out docs/results/rl-21_05-paper
      - python docs/scripts/rl_train.py 21_05.yaml --rules cellworld-2022 --minutes 12 --eval-every 50000 --out docs/results/rl-21_05-cellworld-2022
      - hexplan run 21_05.yaml --planner policy --set plugins.policy.path=docs/results/rl-21_05-paper.zip --set rules=paper -n 200 --seed 2026
      - hexplan run 21_05.yaml --planner policy --set plugins.policy.path=docs/results/rl-21_05-cellworld-2022.zip -n 200 --seed 2026
    results: [docs/results/rl-21_05-paper.jsonl, docs/results/rl-21_05-cellworld-2022.jsonl]

  lab-21_05-curve-tlppo:
    status: current
    digest: 0c47772eb578f317
    doc: docs/reproduce.md
    section: The lab's curve, regenerated
    seeds: sweep seed 2026
    note: the TLPPO (lab profile and hexplan's default) and shortest-path points of the lab's curve, rerun 2026-12-23
    commands:
      - hexplan sweep 21_05.yaml --seed 2026 --set lppo.depth=3 -w 0 --out lab-21_05-tlppo.jsonl -p shortest-path -b 1 -n 200 --variant lab:plugins.tlppo.profile=lab-2022,plugins.pomcp.profile=lab-2022,plugins.particle.profile=lab-2022
      - hexplan sweep 21_05.yaml --seed 2026 --set lppo.depth=3 -w 0 --out lab-21_05-tlppo.jsonl -p tlppo -b 5,10,20,50,100,200,500,1000,2000 -n 200 --variant lab:plugins.tlppo.profile=lab-2022,plugins.pomcp.profile=lab-2022,plugins.particle.profile=lab-2022
      - hexplan sweep 21_05.yaml --seed 2026 --set lppo.depth=3 -w 0 --out lab-21_05-tlppo.jsonl -p tlppo -b 5,10,20,50,100,200,500,1000,2000 -n 200 --variant default
    results: docs/results/lab-21_05-tlppo.jsonl.gz

  lab-21_05-curve:
    status: history
    commit: 44ab30e
    doc: docs/reproduce.md
    section: The lab's curve, regenerated
    seeds: sweep seed 2026
    note: "the POMCP points (lab profile), not rerun: about 1.5 CPU-hours at 2,000 branches and above; hexplan reproduce lab-21_05-curve replays them into a fresh file"
    commands:
      - hexplan sweep 21_05.yaml --seed 2026 --set lppo.depth=3 --workers 2 --out lab-21_05.jsonl -p pomcp -b 10,20,50,100,200,500,1000,2000 -n 100 --variant lab:plugins.tlppo.profile=lab-2022,plugins.pomcp.profile=lab-2022,plugins.particle.profile=lab-2022
      - hexplan sweep 21_05.yaml --seed 2026 --set lppo.depth=3 --workers 2 --out lab-21_05.jsonl -p pomcp -b 5000,10000,20000 -n 100 --variant lab:plugins.tlppo.profile=lab-2022,plugins.pomcp.profile=lab-2022,plugins.particle.profile=lab-2022
    results: docs/results/lab-21_05.jsonl.gz

  ablation-21_05:
    status: history
    commit: 44ab30e
    doc: docs/reproduce.md
    section: From the lab's TLPPO to hexplan's, one change at a time
    digestible: false
    commands: ["hexplan sweep 21_05.yaml --common-seeds ... (docs/reproduce.md and docs/scripts/ablation_variants.sh)"]
    results: docs/results/ablation-21_05.jsonl.gz

  fig4-realtime-21_05:
    status: history
    commit: 5dfe078
    doc: docs/reproduce.md
    section: Fig. 4 in real time
    digestible: false
    seeds: sweep seed 2026; the lab's POMCP with --common-seeds (lockstep and real time paired)
    note: "real time and the rig measure this machine: played again on the corrected clock (issue 19, branch clock, 2026-12-23) with the commands of the section, before the sweeps stamped digests; TLPPO's rows played hexplan's TLPPO defaults before issue 20 (today's profile fixed-margin); the rows of the other planners do not depend on them"
    commands: ["hexplan sweep 21_05.yaml --seed 2026 --set lppo.depth=3 --workers 1 --variant rt:transport=sim-realtime -p tlppo -b 1000,10000 -n 100 -o realtime-21_05.jsonl",
               "hexplan sweep 21_05.yaml --seed 2026 --set lppo.depth=3 --workers 1 --common-seeds --variant lab:... --variant rt-lab:transport=sim-realtime,... -p pomcp -b 1000 -n 40 -o realtime-lab-paired-21_05.jsonl",
               "hexplan sweep 21_05.yaml --seed 2026 --set lppo.depth=3 --set plugins.zenoh.connect=tcp/127.0.0.1:17521 --workers 0 --variant rig:transport=zenoh ... -o rig-tlppo-21_05.jsonl"]
    results: [docs/results/realtime-21_05.jsonl.gz, docs/results/realtime-lab-paired-21_05.jsonl.gz, docs/results/rig-tlppo-21_05.jsonl.gz, docs/results/rig-pomcp-21_05.jsonl.gz, docs/results/realtime-paper-21_05.jsonl.gz]

  fig4-realtime-21_05-old-clock:
    status: history
    commit: d742879
    doc: docs/reproduce.md
    section: Fig. 4 in real time
    digestible: false
    commands: ["(docs/reproduce.md, History: Fig. 4 of 2026-12-16)"]
    results: [docs/results/realtime-21_05.history-d742879.jsonl.gz, docs/results/rig-tlppo-21_05.history-d742879.jsonl.gz, docs/results/rig-pomcp-21_05.history-d742879.jsonl.gz]

  habitat-bench-21_05:
    status: history
    commit: 5dfe078
    doc: docs/habitat.md
    section: Survival on the corrected clock (issue 19)
    digestible: false
    note: "bench habitat measures this machine: played again on the corrected clock (issue 19, branch clock, 2026-12-23), with the bench before issue 25; TLPPO's rows played hexplan's TLPPO defaults before issue 20 (today's profile fixed-margin); the rows of the other planners do not depend on them"
    commands: ["hexplan bench habitat 21_05.yaml -b 1000 -n 30 --time-scale 1 --compare --seed 0 (and --set rules=paper; arenas/cellworld-2022.yaml)"]
    results: [docs/results/habitat-bench-21_05-clock.json, docs/results/habitat-bench-21_05-paper-clock.json, docs/results/habitat-bench-cellworld-2022-clock.json]

  fast-predator-21_05:
    status: history
    commit: 88995ec
    doc: docs/reproduce.md
    section: The fast predator (item 6)
    digestible: false
    note: "chosen and measured on seed 2026; confirmation seeds are issue 19, item 5 (the stats helper)"
    commands: ["hexplan run 21_05.yaml -p tlppo -b 1000 -n 200 --seed 2026 ... (docs/reproduce.md)"]

  sweep-21_05-2026-12-12:
    status: history
    commit: db9fd15
    doc: docs/reproduce.md
    section: "Earlier runs (2026-12-12): the preset's earlier rules, hexplan's planners"
    digestible: false
    commands: ["hexplan sweep 21_05.yaml --episodes 200 --seed 2026 --out sweep-21_05.jsonl ... (docs/reproduce.md § The commands)"]
    results: [docs/results/sweep-21_05.jsonl.gz, docs/results/baseline-21_05.jsonl.gz, docs/results/21_05-summary.json, docs/results/21_05-summary.md]

  arena-bench:
    status: history
    commit: 088ba88
    doc: docs/arena-bench.md
    section: Results
    digestible: false
    note: "bench arenas (not a sweep: no digest); played again on 2026-12-23 on the code of 088ba88, with paired tests and Holm"
    commands: ["hexplan bench arenas --count 60 --episodes 100 --pomcp-episodes 50 --set plugins.particle.particles=250 ... (docs/arena-bench.md)"]
    results: [docs/results/arena-bench.jsonl.gz, docs/results/arena-bench.md]

  tlppo-variants-21_05:
    status: history
    commit: e7260fb
    doc: docs/planners.md
    section: Why TLPPO falls short / variants
    digestible: false
    commands: ["python docs/scripts/tlppo_variants.py ... and hexplan run 21_05.yaml ... --seed 0 (docs/planners.md)"]
    results: docs/scripts/tlppo-variants.jsonl

  arenas-users-write:
    status: history
    commit: 321442e
    doc: docs/planners.md
    section: "Arenas users write: no planner waits forever"
    digestible: false
    commands: ["hexplan run ARENA --planner tlppo -n 60 --set plugins.tlppo.min_share=S ... (docs/planners.md)"]

  pomcp-headline-21_05:
    status: history
    commit: 088ba88
    doc: docs/reproduce.md
    section: The lab's POMCP at the paper's budgets (issue 19, item 6)
    digestible: false
    note: played on 088ba88 before sweeps stamped digests; 175,000 still running (the commands resume)
    commands:
      - hexplan sweep 21_05.yaml --set lppo.depth=3 --workers 1 -p pomcp --variant lab:plugins.pomcp.profile=lab-2022,plugins.particle.profile=lab-2022 --seed 31337 -b 5000 -n 200 --out pomcp-5000-fresh-21_05.jsonl
      - hexplan sweep 21_05.yaml --set lppo.depth=3 --workers 1 -p pomcp --variant lab:plugins.pomcp.profile=lab-2022,plugins.particle.profile=lab-2022 --seed 2026 -b 175000 -n 100 --out pomcp-headline-21_05.jsonl
    results: [docs/results/pomcp-5000-fresh-21_05.jsonl.gz, docs/results/pomcp-headline-21_05.jsonl.gz]

  lab-pursue-21_05:
    status: current
    digest: 2e0175e34dd7a258
    doc: docs/planners.md
    section: "The lab's 2022 planners: `profile: lab-2022`"
    seeds: sweep seed 2026, common seeds
    commands:
      - hexplan sweep 21_05.yaml --seed 2026 --set lppo.depth=3 -w 1 -q --common-seeds -p tlppo,pomcp -b 100 -n 200 --variant lab:plugins.tlppo.profile=lab-2022,plugins.pomcp.profile=lab-2022,plugins.particle.profile=lab-2022 --variant lab-pursue:plugins.tlppo.profile=lab-2022,plugins.pomcp.profile=lab-2022,plugins.particle.profile=lab-2022,predator.pursue_after_random_turn=true -o lab-pursue-21_05.jsonl
    results: docs/results/lab-pursue-21_05.jsonl.gz

  adaptation-21_05:
    status: history
    commit: 5dfe078
    doc: docs/fitting.md
    section: "Measured: a wrong fixed model, adaptation, the true model"
    digestible: false
    seeds: run seed 0 (jitter and floor chosen on seeds 1000 onwards)
    note: hexplan bench adaptation (sequential runs of hexplan.Session, not sweeps, so no digest); a rerun of the commands on a records file that holds every condition prints the table without playing; TLPPO's rows played hexplan's TLPPO defaults before issue 20 (today's profile fixed-margin); the rows of the other planners do not depend on them
    commands:
      - hexplan bench adaptation 21_05.yaml -p tlppo -b 100 -n 500 --seed 0 --wrong-speed 0.4 --set predator.speed=1.0 -o adaptation-tlppo-100-speed1.0.jsonl
      - hexplan bench adaptation 21_05.yaml -p pomcp -b 100 -n 500 --seed 0 --wrong-speed 0.4 --set predator.speed=1.0 -o adaptation-pomcp-100-speed1.0.jsonl
      - hexplan bench adaptation 21_05.yaml -p tlppo -b 100 -n 500 --seed 0 --wrong-speed 0.4 --set predator.speed=0.6 -o adaptation-tlppo-100-speed0.6.jsonl
      - hexplan bench adaptation 21_05.yaml -p pomcp -b 100 -n 500 --seed 0 --wrong-speed 0.4 --set predator.speed=0.6 -o adaptation-pomcp-100-speed0.6.jsonl
      - hexplan bench adaptation 21_05.yaml -p tlppo -b 1000 -n 200 --seed 0 --wrong-speed 0.4 --set predator.speed=1.0 -o adaptation-tlppo-1000-speed1.0.jsonl
      - hexplan bench adaptation 21_05.yaml -p tlppo -b 100 -n 500 --seed 0 -o adaptation-tlppo-100-right.jsonl
      - hexplan bench adaptation 21_05.yaml -p pomcp -b 100 -n 500 --seed 0 -o adaptation-pomcp-100-right.jsonl
      - hexplan bench adaptation 21_05.yaml -p tlppo -b 1000 -n 200 --seed 0 -o adaptation-tlppo-1000-right.jsonl
      - hexplan bench adaptation 21_05.yaml -p pomcp -b 100 -n 500 --seed 0 --wrong-speed 0.4 --set predator.speed=1.0 --set plugins.adaptive.carry=false --conditions adaptive,true -o adaptation-pomcp-100-speed1.0-nocarry.jsonl
      - hexplan bench adaptation 21_05.yaml -p pomcp -b 100 -n 200 --seed 0 --wrong-speed 0.4 --set rules=paper --set predator.speed=1.0 -o adaptation-pomcp-100-speed1.0-paper.jsonl
      - hexplan bench adaptation 21_05.yaml -p tlppo -b 100 -n 200 --seed 0 --wrong-speed 0.4 --set rules=paper --set predator.speed=1.0 -o adaptation-tlppo-100-speed1.0-paper.jsonl
    results: [docs/results/adaptation-tlppo-100-speed1.0-21_05.jsonl.gz, docs/results/adaptation-pomcp-100-speed1.0-21_05.jsonl.gz, docs/results/adaptation-tlppo-100-speed0.6-21_05.jsonl.gz, docs/results/adaptation-pomcp-100-speed0.6-21_05.jsonl.gz, docs/results/adaptation-tlppo-1000-speed1.0-21_05.jsonl.gz, docs/results/adaptation-tlppo-100-right-21_05.jsonl.gz, docs/results/adaptation-pomcp-100-right-21_05.jsonl.gz, docs/results/adaptation-tlppo-1000-right-21_05.jsonl.gz, docs/results/adaptation-pomcp-100-speed1.0-nocarry-21_05.jsonl.gz, docs/results/adaptation-pomcp-100-speed1.0-paper-21_05.jsonl.gz, docs/results/adaptation-tlppo-100-speed1.0-paper-21_05.jsonl.gz]

  mismatch-models:
    status: history
    commit: 5dfe078
    doc: docs/fitting.md
    section: "What a wrong model costs"
    digestible: false
    seeds: sweep seed 0
    note: hexplan bench mismatch (a sweep of model errors, written by its own command, so no digest); gunzip a record and pass it as -o to print its table without playing. bench-021-walls.yaml is kept beside the records.; TLPPO's rows played hexplan's TLPPO defaults before issue 20 (today's profile fixed-margin); the rows of the other planners do not depend on them
    commands:
      - hexplan bench mismatch 21_05.yaml --set rules=cellworld-2022 -p shortest-path,tlppo,pomcp -b 100 -n 100 -w 1 -o mismatch-21_05-cellworld-2022.jsonl
      - hexplan bench mismatch cluttered.yaml --set rules=cellworld-2022 -p shortest-path,tlppo,pomcp -b 100 -n 100 -w 1 -o mismatch-cluttered-cellworld-2022.jsonl
      - hexplan bench mismatch bench-021-walls.yaml --set rules=cellworld-2022 -p shortest-path,tlppo,pomcp -b 100 -n 100 -w 1 -o mismatch-bench-021-walls-cellworld-2022.jsonl
      - hexplan bench mismatch 21_05.yaml --set rules=paper -p shortest-path,tlppo,pomcp -b 100 -n 100 -w 1 -o mismatch-21_05-paper.jsonl
      - hexplan bench mismatch cluttered.yaml --set rules=paper -p shortest-path,tlppo,pomcp -b 100 -n 100 -w 1 -o mismatch-cluttered-paper.jsonl
      - hexplan bench mismatch bench-021-walls.yaml --set rules=paper -p shortest-path,tlppo,pomcp -b 100 -n 100 -w 1 -o mismatch-bench-021-walls-paper.jsonl
      - hexplan bench mismatch 21_05.yaml --set rules=cellworld-2022 -p tlppo,pomcp -b 1000 -n 100 -w 1 -o mismatch-21_05-cellworld-2022-1000.jsonl
      - hexplan bench mismatch 21_05.yaml --set rules=paper -p tlppo,pomcp -b 1000 -n 100 -w 1 -o mismatch-21_05-paper-1000.jsonl
    results: [docs/results/mismatch-21_05-cellworld-2022.jsonl.gz, docs/results/mismatch-cluttered-cellworld-2022.jsonl.gz, docs/results/mismatch-bench-021-walls-cellworld-2022.jsonl.gz, docs/results/mismatch-21_05-paper.jsonl.gz, docs/results/mismatch-cluttered-paper.jsonl.gz, docs/results/mismatch-bench-021-walls-paper.jsonl.gz, docs/results/mismatch-21_05-cellworld-2022-1000.jsonl.gz, docs/results/mismatch-21_05-paper-1000.jsonl.gz]

  fitting-21_05:
    status: history
    commit: 99615d7
    doc: docs/fitting.md
    section: "Recovery: does the fit find what played?"
    digestible: false
    note: hexplan bench fit (repeated fits, not a sweep); the 500-episode rows were completed on 2026-12-23 on main after 907d94b (the fit's code unchanged since 99615d7)
    commands:
      - hexplan bench fit 21_05.yaml -n 20 --repetitions 20 --seed 1000 -o recovery-lab.jsonl
      - hexplan bench fit 21_05.yaml --set rules=paper -n 20 --repetitions 20 --seed 1000 -o recovery-paper.jsonl
      - hexplan bench fit 21_05.yaml -n 500 --repetitions 3 --seed 1000 -o recovery-lab.jsonl
      - hexplan bench fit 21_05.yaml --set rules=paper -n 500 --repetitions 3 --seed 1000 -o recovery-paper.jsonl
    results: [docs/results/recovery-lab-21_05.jsonl.gz, docs/results/recovery-paper-21_05.jsonl.gz]
