"""Training: stable-baselines3 agents for the NES tasks, compared with every baseline.

``python train.py`` (or ``python -m training``) runs :func:`training.run.main`; the
hyperparameters are the rl-baselines3-zoo style files in ``training/hyperparams/``, shipped
with the package. Training consumes the evaluation protocol of :mod:`baselines`; nothing in
``nes_env`` or ``baselines`` imports from here.
"""
