"""Training and evaluation of stable-baselines3 agents on the fvvha_gym
environments (needs the ``train`` extra).

Commands (run from the repository root)::

    python -m agents.train --algo sac --env fvvha_gym/ValveLiftRandomized-v3 --timesteps 200000 --output runs/sac-residual
    python -m agents.train --config residual --seed 0 --output runs/residual
    python -m agents.sweep --configs residual gains residual-ilc --seeds 0 1 2 --output runs/sweep
    python -m agents.evaluate --agent residual=runs/residual --output reports/residual

``agents/configs.yml`` names the agent configurations; ``agents.sweep`` needs
the ``sweep`` extra (Ray Tune).

``agents/hyperparams/<algo>.yml`` holds the hyperparameters per environment id.
"""
