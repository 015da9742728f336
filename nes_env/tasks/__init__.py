"""The airfoil–NES tasks without Gymnasium: what the environments are thin shells over.

- :mod:`~nes_env.tasks.config`: every keyword (:class:`EnvConfig`), its range, and the
  packed constants the kernels read;
- :mod:`~nes_env.tasks.device`: the NES device (action ↔ physical settings, its response,
  the work of every change, the energy store);
- :mod:`~nes_env.tasks.observation`, :mod:`~nes_env.tasks.reward`: what the agent sees and
  is paid;
- :mod:`~nes_env.tasks.step`: the compiled control step and the layouts of a workspace and
  of a step's info;
- :mod:`~nes_env.tasks.episode`: the reset (flight condition, reset gust);
- :mod:`~nes_env.tasks.disturbance`: gusts and turbulence during an episode;
- :mod:`~nes_env.tasks.passive`: whole episodes of passive designs, batched.
"""
