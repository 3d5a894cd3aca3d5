# SAC hyperparameters per environment id (rl-zoo3 style, plain data only).
# Own keys: n_timesteps, n_envs, policy, normalize (true/false or VecNormalize
# arguments), env_kwargs, initial_action_scale (factor on the initial weights
# of the action mean, so a residual starts near zero); every other key is an
# argument of stable_baselines3.SAC.
#
# The -v2 entries hold only keys that rl-zoo3 reads too, so this file is its
# --conf-file as it is (docs/agents.md); their initial action scale is set by
# the configurations (agents/configs.yml, override).

_sac: &sac
  n_timesteps: 200000
  n_envs: 8
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  use_sde: true
  use_sde_at_warmup: true
  policy_kwargs: {net_arch: [128, 128], log_std_init: -2.0}

default: &default
  <<: *sac
  initial_action_scale: 0.01

# The shipped residual agent: residual of up to the whole valve range (10
# units) on BIF, random cycles on randomized plants, landings weighted 100
# (1 per (m/s)^2 let the agent trade seating speed for tracking). With 5
# units BIF's pressure loop absorbs the residual (README, agents).
fvvha_gym/ValveLiftRandomized-v0:
  <<: *default
  env_kwargs: {residual_scale: 10.0, reward_weights: {landing: 100.0}}

# The shipped gain-scheduling agent: factors 1/4 to 4 on the paper's gains.
fvvha_gym/ValveLiftGainsRandomized-v0:
  <<: *default
  env_kwargs: {gain_range: 4.0}

# The real-valve ids: the same settings; the residual's scale is the id's own
# (residual_scale, chosen for the matched-gain loop).
fvvha_gym/ValveLiftRandomized-v1:
  <<: *default
  env_kwargs: {reward_weights: {landing: 100.0}}

fvvha_gym/ValveLiftGainsRandomized-v1:
  <<: *default
  env_kwargs: {gain_range: 4.0}

# The -v2 ids: the same settings (rl-zoo3 reads these entries as they are).
fvvha_gym/ValveLift-v2:
  <<: *sac

fvvha_gym/ValveLiftRandomized-v2:
  <<: *sac

fvvha_gym/ValveLiftGainsRandomized-v2:
  <<: *sac
  env_kwargs: {gain_range: 4.0}

# The -v3 ids: the same settings.
fvvha_gym/ValveLift-v3:
  <<: *sac

fvvha_gym/ValveLiftRandomized-v3:
  <<: *sac

fvvha_gym/ValveLiftGainsRandomized-v3:
  <<: *sac
  env_kwargs: {gain_range: 4.0}
