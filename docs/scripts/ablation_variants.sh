# The ablation chains of docs/reproduce.md (issue 9, item 4): each variant is the previous one plus one change.
# Use: source docs/scripts/ablation_variants.sh; then hexplan sweep ... "${TLPPO_CHAIN[@]}" (see docs/reproduce.md).
LAB="plugins.tlppo.profile=lab-2022,plugins.pomcp.profile=lab-2022,plugins.particle.profile=lab-2022"
T1="$LAB,plugins.tlppo.choose=value"
T2="$T1,plugins.particle.count=fixed"
T3="$T2,plugins.particle.updates=hexplan"
T4="$T3,plugins.tlppo.horizon_value=free-run"
T5="$T4,plugins.tlppo.horizon=150"
T6="$T5,plugins.tlppo.backup=discounted"
T7="$T6,plugins.tlppo.step_reward=null,plugins.tlppo.discount=null,plugins.tlppo.capture_reward=null,plugins.tlppo.goal_reward=null,plugins.tlppo.timeout_reward=null"
T8="$T7,plugins.tlppo.patience=20,plugins.tlppo.deadline=true"
T9="$T8,plugins.tlppo.search=hexplan,plugins.tlppo.rollout=goal"
T10="$T9,plugins.tlppo.prior=3"
T11="$T10,plugins.tlppo.detour_margin=1,plugins.tlppo.shortest_path_arm=true"
TLPPO_CHAIN=(--variant "lab:$LAB" --variant "t1-choice:$T1" --variant "t2-count:$T2" --variant "t3-updates:$T3"
  --variant "t4-free-run:$T4" --variant "t5-horizon:$T5" --variant "t6-backup:$T6" --variant "t7-rewards:$T7"
  --variant "t8-patience:$T8" --variant "t9-search:$T9" --variant "t10-prior:$T10" --variant "t11-margin:$T11"
  --variant "default" --variant "default-depth1:lppo.depth=1")
P1="$LAB,plugins.pomcp.choose=visits"
P2="$P1,plugins.particle.count=fixed"
P3="$P2,plugins.particle.updates=hexplan"
P4="$P3,plugins.pomcp.horizon_value=free-run"
P5="$P4,plugins.pomcp.backup=discounted"
P6="$P5,plugins.pomcp.exploration=5"
P7="$P6,plugins.pomcp.discount=null"
P8="$P7,plugins.pomcp.patience=20,plugins.pomcp.deadline=true"
P9="$P8,plugins.pomcp.search=hexplan"
P10="$P9,plugins.pomcp.rollout=goal"
POMCP_CHAIN=(--variant "lab:$LAB" --variant "p1-choice:$P1" --variant "p2-count:$P2" --variant "p3-updates:$P3"
  --variant "p4-free-run:$P4" --variant "p5-backup:$P5" --variant "p6-exploration:$P6" --variant "p7-discount:$P7"
  --variant "p8-patience:$P8" --variant "p9-search:$P9" --variant "default" --variant "p10-goal-rollout:$P10")
# the rows of the two tables, in chain order (hexplan plot --by-budget ... --variant "$TLPPO_ORDER")
TLPPO_ORDER=lab,t1-choice,t2-count,t3-updates,t4-free-run,t5-horizon,t6-backup,t7-rewards,t8-patience,t9-search,t10-prior,t11-margin,default,default-depth1
POMCP_ORDER=lab,p1-choice,p2-count,p3-updates,p4-free-run,p5-backup,p6-exploration,p7-discount,p8-patience,p9-search,default,p10-goal-rollout
