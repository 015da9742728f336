"""Training: stable-baselines3 agents for the NES tasks, compared with every baseline.

:func:`training.run.train` trains and reports one run; the ``train`` command
(``python train.py``, ``nes-env train``) parses its options. The hyperparameters are the
rl-baselines3-zoo style files in ``training/hyperparams/``, shipped with the package.
Training sits above the evaluation protocol and the baselines; only the command line
imports from here.
"""
