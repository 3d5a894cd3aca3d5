# Agent configurations. Each one trains with
#
#     python -m agents.train --config NAME --seed N --output DIR
#
# (or a grid of them with `python -m agents.sweep`). Keys: algo, env (an id),
# env_kwargs (over the hyperparameter entry's), override (hyperparameters over
# the entry's), timesteps, constraint (the landing constraint,
# agents/constraint.py), description. Command-line options win over these.
#
# The -v2 configurations (residual, gains, residual-ilc) train on random
# cycles on randomized true plants (the -v2 "Randomized" ids: the seal
# friction up to 1.5x and the moving mass +-20 % among them, the mismatch
# where BIF loses most), with 30 % of the episodes on the nominal plant
# itself (nominal_share), on the -v2 sensors, with
# - tracking normalized per cycle, so that a 1200 r/min cycle counts as much
#   as a 120 r/min one with ten times its steps;
# - landings weighted 100 per (m/s)^2 in the reward, and constrained: a
#   Lagrange multiplier on the landing cost (speed in excess of 0.3 m/s)
#   keeps its mean per cycle within 0.1 m/s (a policy that seats every cycle
#   at 0.4 m/s is at the budget);
# - a residual of 1 = 1 valve unit (the id's RESIDUAL_SCALE_V2), measured
#   against twice that by the residual-scale2 run below (docs/agents-results.md).
# The -v1 configurations (*-v1) are those of the shipped -v1 agents.

_sac_v2: &sac_v2
  algo: sac
  timesteps: 400000
  override: {initial_action_scale: 0.01}

_training_v2: &training_v2
  nominal_share: 0.3
  tracking_normalization: cycle
  reward_weights: {landing: 100.0}

_landing: &landing
  budget: 0.1
  learning_rate: 500.0
  update_every: 10000
  multiplier: 0.0

residual:
  <<: *sac_v2
  description: valve-command residual on BIF (-v2)
  env: fvvha_gym/ValveLiftRandomized-v2
  env_kwargs: *training_v2
  constraint: *landing

gains:
  <<: *sac_v2
  description: gain scheduling of BIF, factors 1/4 to 4 on k_1, k_2, k_vs, k_vc (-v2)
  env: fvvha_gym/ValveLiftGainsRandomized-v2
  env_kwargs: *training_v2
  constraint: *landing

residual-ilc:
  <<: *sac_v2
  description: valve-command residual on BIF+ILC (-v2)
  env: fvvha_gym/ValveLiftRandomized-v2
  env_kwargs: {<<: *training_v2, baseline: bif+ilc}
  constraint: *landing

# The residual scale, measured: the residual configuration at twice the
# id's scale (seed 0).
residual-scale2:
  <<: *sac_v2
  description: the residual configuration with a residual of 1 = 2 valve units (-v2)
  env: fvvha_gym/ValveLiftRandomized-v2
  env_kwargs: {<<: *training_v2, residual_scale: 2.0}
  constraint: *landing

# The -v3 benchmark's check (docs/agents-results.md): the residual
# configuration's settings on the -v3 reward, observation and cost, with a
# budget that BIF itself meets and a bounded multiplier. The constraint bounds
# the landing part of the cost alone (late closing is the reward's closing
# term): on the whole cost, its late-closing part paid for hard landings.
# BIF's landing part on this training distribution is 0.155 per cycle (512
# cycles of 256 episodes, nominal_share 0.3; tests/test_v3.py measures it);
# the budget is 0.16. The multiplier stops at 100: a landing with BIF's
# excess then costs 15, a hover through the rest of a 1200 r/min cycle 270.
_spec_constraint: &spec_constraint
  part: cost_landing
  budget: 0.16
  learning_rate: 20.0
  update_every: 10000
  multiplier: 0.0
  max_multiplier: 100.0

residual-v3:
  <<: *sac_v2
  description: valve-command residual on BIF (-v3), the benchmark's check run
  env: fvvha_gym/ValveLiftRandomized-v3
  env_kwargs: {nominal_share: 0.3}
  constraint: *spec_constraint

# The check run with both parts of the cost bounded, each by a multiplier of
# its own (docs/agents-results.md): the landing part as above, the late
# closing part at BIF's own, 0.858 per cycle on this distribution
# (tests/test_v3.py measures it), rounded up to 0.86.
residual-v3-parts:
  <<: *sac_v2
  description: the check run with the landing and the late-closing part each bounded (-v3)
  env: fvvha_gym/ValveLiftRandomized-v3
  env_kwargs: {nominal_share: 0.3}
  constraint:
    - *spec_constraint
    - {part: cost_late_closing, budget: 0.86, learning_rate: 20.0, update_every: 10000, multiplier: 0.0, max_multiplier: 100.0}

# The check run at a discount that sees the closing: residual-v3 with gamma
# 0.995 a step (a horizon of 200 steps, 40 ms) instead of 0.98 (50 steps,
# 10 ms). At 0.98 a step off the seat 20 ms (100 steps) after a decision
# weighs 0.13 of its reward in that decision's value, at 0.995 0.61; the -v3
# reward itself, undiscounted, ranks BIF above the late-closing check runs
# (docs/agents-results.md).
residual-v3-horizon:
  <<: *sac_v2
  description: the check run with a discount of 0.995 a step (-v3)
  env: fvvha_gym/ValveLiftRandomized-v3
  env_kwargs: {nominal_share: 0.3}
  override: {initial_action_scale: 0.01, gamma: 0.995}
  constraint: *spec_constraint

# The same on the nominal plant only (nominal_share 1): whether the
# randomized plants are what keeps SAC from BIF's closing on the nominal
# cases the check scores (a diagnostic of the check, not its settings).
residual-v3-nominal:
  <<: *sac_v2
  description: the check run with a discount of 0.995 a step, on the nominal plant only (-v3)
  env: fvvha_gym/ValveLiftRandomized-v3
  env_kwargs: {nominal_share: 1.0}
  override: {initial_action_scale: 0.01, gamma: 0.995}
  constraint: *spec_constraint

# The check run with the actor held for its first 50 000 steps
# (actor_warmup_steps): residual-v3-horizon whose critic first learns the
# values of BIF itself (the initial residual is near zero) before the actor
# follows it. Every earlier check run ended farther from BIF's closing than
# it started.
residual-v3-warmup:
  <<: *sac_v2
  description: the check run with a discount of 0.995 a step and the actor held for 50 000 steps (-v3)
  env: fvvha_gym/ValveLiftRandomized-v3
  env_kwargs: {nominal_share: 0.3}
  timesteps: 300000
  override: {initial_action_scale: 0.01, gamma: 0.995, actor_warmup_steps: 50000}
  constraint: *spec_constraint

# The check run with a smaller residual authority: residual-v3-horizon with
# a residual of 1 = 0.25 valve units (the id's scale is 1), so that the
# actor's exploration and its errors near the seat move the valve less than
# the seat logic's own drain opening (0.3 valve units).
residual-v3-small:
  <<: *sac_v2
  description: the check run with a discount of 0.995 a step and a residual of 1 = 0.25 valve units (-v3)
  env: fvvha_gym/ValveLiftRandomized-v3
  env_kwargs: {nominal_share: 0.3, residual_scale: 0.25}
  timesteps: 300000
  override: {initial_action_scale: 0.01, gamma: 0.995}
  constraint: *spec_constraint

# The check run with the residual held near zero by the reward's effort term:
# residual-v3-horizon with an effort weight of 0.3 per residual^2 a step
# (-v3's is 0.01), so that a residual of 1 costs more a step (0.3) than BIF's
# whole tracking term at 12 mm (about 0.2) and the actor leaves BIF's command
# only where the critic sees it pay. The -v3 landing and closing weights
# are restated because reward_weights replaces the id's mapping.
residual-v3-effort:
  <<: *sac_v2
  description: the check run with a discount of 0.995 a step and an effort weight of 0.3 (-v3)
  env: fvvha_gym/ValveLiftRandomized-v3
  env_kwargs: {nominal_share: 0.3, reward_weights: {landing: 100.0, closing: 5.0, effort: 0.3}}
  timesteps: 300000
  override: {initial_action_scale: 0.01, gamma: 0.995}
  constraint: *spec_constraint

# Both of the last two: a residual of 1 = 0.25 valve units (the soft landings
# of residual-v3-small) and the effort weight of residual-v3-effort (its
# on-time closing), 0.3 per residual^2 a step, i.e. 4.8 per valve unit^2.
residual-v3-small-effort:
  <<: *sac_v2
  description: the check run with a discount of 0.995 a step, a residual of 1 = 0.25 valve units and an effort weight of 0.3 (-v3)
  env: fvvha_gym/ValveLiftRandomized-v3
  env_kwargs: {nominal_share: 0.3, residual_scale: 0.25, reward_weights: {landing: 100.0, closing: 5.0, effort: 0.3}}
  timesteps: 300000
  override: {initial_action_scale: 0.01, gamma: 0.995}
  constraint: *spec_constraint

# The -v1 configurations: 30 % nominal episodes, the evaluation's sensor
# noise, landings weighted 100 per (m/s)^2, no constraint.
_common_v1: &common_v1
  algo: sac
  timesteps: 200000

_training_plants_v1: &training_plants_v1
  nominal_share: 0.3
  sensor_noise: {lift: 5.0e-6, p_b: 5000.0, p_c: 5000.0, p_d: 5000.0, spool: 0.01}
  reward_weights: {landing: 100.0}

residual-v1:
  <<: *common_v1
  description: valve-command residual on BIF (-v1)
  env: fvvha_gym/ValveLiftRandomized-v1
  env_kwargs: *training_plants_v1

gains-v1:
  <<: *common_v1
  description: gain scheduling of BIF (factors 1/4 to 4 on k_1, k_2, k_vs, k_vc) (-v1)
  env: fvvha_gym/ValveLiftGainsRandomized-v1
  env_kwargs: *training_plants_v1

residual-ilc-v1:
  <<: *common_v1
  description: valve-command residual on BIF+ILC (-v1)
  env: fvvha_gym/ValveLiftRandomized-v1
  env_kwargs: {<<: *training_plants_v1, baseline: bif+ilc}
