"""Model-predictive control of the NES with a perfect model: how good the device could be.

At every control step :class:`MPCController` plans the device's commands over a receding
horizon and applies the first one. Its predictions are the task's own compiled control step
flown from copies of the env's rows (:func:`nes_env.tasks.planning.sequence_returns`): the
same self-powered store, actuator lag, energy ledger and reward as the env — no second copy
of the dynamics. It knows the whole state of wing, sink and device now (more than any sensor
gives: a yardstick, not a deployable controller) but not the future disturbance: the gust
velocity is held at its present value over the horizon, so it is causal.

The optimiser samples (the batch kernel flows thousands of candidate sequences per call):

- ``"mppi"`` (model-predictive path integral, Williams et al. 2017): candidates around the
  last plan shifted by one step, averaged with weights ``exp(J / λ)``, λ a ``temperature``
  times the spread of the candidates' objectives;
- ``"cem"`` (the cross-entropy method): ``iterations`` rounds, each refitting the mean and
  spread of the sampling distribution to the best ``elite`` fraction.

Every plan also holds the shifted last plan itself and the nine held commands of the
{−1, 0, 1}² grid, so it never does worse on its objective than holding any of them. Which
optimiser and settings are the default is measured in ``benchmarks/bench_mpc.py`` (docs:
docs/baselines.md, "Model-predictive control").

Its objective is the task's return by default (the yardstick). ``objective`` weighs the
reward's terms differently for the planner alone (say ``{"pitch_weight": 10}``): the env it
flies, and so every score it is judged by, keeps the task's reward.

Its prediction is the task's own step, RK4 step for RK4 step, by default.
``prediction_substeps`` flies the plans with fewer, longer RK4 steps a control interval
(the task of ``max_substep`` = control interval / ``prediction_substeps``, its actuator lag
exact for that step): nearly all of the planner's time is its prediction, and 5 steps of
2 ms in place of 10 of 1 ms took 0.7x the time (a teacher's rounds, docs/results.md), at
the cost of a model no longer the env's to the last bit. For a teacher, whose labels are
its only output, not for the yardstick.

It is a *model-based* policy: the evaluation protocol and the closed-loop diagram call
``act(obs, batch)`` with the task's :class:`~nes_env.tasks.batch.TaskBatch` (see
:func:`nes_env.envs.policy.act`); it is not a function of the observation alone.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nes_env.envs import SEMI_ACTIVE_ID, semi_active_kwargs
from nes_env.params import ParameterError, check_count, check_value
from nes_env.tasks.config import CONST, EnvConfig
from nes_env.tasks.planning import sequence_returns
from nes_env.tasks.step import INFO, WORKSPACE

from .configs import named_config

__all__ = ["METHODS", "OBJECTIVE_KEYS", "MPCController", "aimed_name", "held_grid",
           "mpc_placement"]

METHODS = ("mppi", "cem")
# the reward keywords the planner's objective may weigh in place of the task's
OBJECTIVE_KEYS = ("pitch_weight", "plunge_weight", "change_weight", "work_weight",
                  "failure_cost")
# the packed constants they set (the failure's step cost follows the weights unless given)
_WEIGHTS = ("pitch_weight", "plunge_weight", "change_weight", "work_weight",
            "failure_step_cost")
# the packed constants of the RK4 step (a coarser prediction sets them)
_STEP = ("dt", "substeps", "actuator_decay")
_COMMAND = WORKSPACE.slice("command")
_GUST = INFO.slice("gust_velocity").start


def mpc_placement() -> dict:
    """The task keywords the MPC flies with by default: the NES of the best passive design
    (optimized-passive: mass, location, and its settings as the device's start), as the
    classical laws and the default training run."""
    nes = named_config("optimized-passive")["nes"]
    return {"nes_mass_ratio": nes.mass_ratio, "nes_location": nes.location,
            "nes_stiffness": nes.k_n2, "nes_damping": nes.C_y2}


def held_grid(k: int) -> np.ndarray:
    """The 3^k held commands with every entry in {−1, 0, 1}."""
    axes = np.meshgrid(*[np.array([-1.0, 0.0, 1.0])] * k, indexing="ij")
    return np.stack([a.ravel() for a in axes], axis=1)


class MPCController:
    """Receding-horizon control of the semi-active task with a perfect model (module doc).

    ``horizon`` [s]: the planning horizon (whole control steps); ``samples``: candidate
    sequences per plan and row; ``method``: "mppi" or "cem"; ``iterations``: sampling rounds
    per control step; ``noise``: the sampling spread (normalised command); ``temperature``:
    MPPI's λ as a fraction of the objectives' spread; ``elite``: CEM's kept fraction;
    ``seed``: the sampling generator's seed (the same seed, the same plans);
    ``env_kwargs``/``env_id``: the task it acts in (default: the best passive placement in
    ``AirfoilNES-v1``); ``objective``: reward keywords of :data:`OBJECTIVE_KEYS` the plans
    are scored by in place of the task's (None: the task's return);
    ``prediction_substeps``: RK4 steps a control interval in the prediction, 1 to the
    task's own (None or the task's own: the exact prediction, kept as None); ``name``: what the
    evaluation calls it (default "mpc", or for an objective or a coarser prediction
    :func:`aimed_name`'s, so such a planner is never reported as the yardstick)."""

    uses_model = True
    stateful = True  # its plans: reset() before a batch of episodes

    def __init__(self, *, horizon: float = 0.3, samples: int = 128, method: str = "mppi",
                 iterations: int = 1, noise: float = 0.5, temperature: float = 0.1,
                 elite: float = 0.125, seed: int = 0, env_kwargs: dict | None = None,
                 env_id: str = SEMI_ACTIVE_ID, name: str | None = None,
                 objective: dict | None = None, prediction_substeps: int | None = None):
        if method not in METHODS:
            raise ParameterError("method", method, "one of " + ", ".join(METHODS))
        self.env_id = env_id
        self.env_kwargs = dict(mpc_placement() if env_kwargs is None else env_kwargs)
        self.config = EnvConfig.from_kwargs(**semi_active_kwargs(env_id, **self.env_kwargs))
        # what the planner scores by: the task's reward with the objective's weights
        self.objective, self.planning = _objective(objective, env_id, self.env_kwargs,
                                                   self.config)
        if prediction_substeps is not None:  # the task's own count is the exact prediction
            prediction_substeps = check_count("prediction_substeps", prediction_substeps, 1,
                                              self.config.substeps)
        self.prediction_substeps = (None if prediction_substeps == self.config.substeps
                                    else prediction_substeps)
        self._planned = _planned_constants(self.config, self.planning, self.objective,
                                           self.prediction_substeps)
        self.k = len(self.config.tunable)
        if self.k == 0:
            raise ParameterError("env_kwargs", self.env_kwargs, "a task with a tunable setting")
        self.horizon_steps = round(check_value("horizon", horizon, low=self.config.control_dt,
                                               high=5.0, unit="s") / self.config.control_dt)
        self.fixed = held_grid(self.k)
        self.samples = check_count("samples", samples, len(self.fixed) + 2, 4096)
        self.method = method
        self.iterations = check_count("iterations", iterations, 1, 20)
        self.noise = check_value("noise", noise, low=1e-3, high=2.0)
        self.temperature = check_value("temperature", temperature, low=1e-4, high=10.0)
        self.elite = check_value("elite", elite, low=0.01, high=0.5)
        self.seed = check_count("seed", seed, 0, 2**32 - 1)
        # the command's entries the action writes (the workspace holds both settings)
        self._tuned = [("stiffness", "damping").index(t) for t in self.config.tunable]
        self.__name__ = name or aimed_name(self.objective, self.prediction_substeps)
        self.reset()

    def reset(self) -> None:
        """Forget the plans (and restart the sampling generator): the next call starts anew."""
        self.rng = np.random.default_rng(self.seed)
        self._plan: np.ndarray | None = None
        self._steps: np.ndarray | None = None

    def __call__(self, obs):
        raise TypeError(f"{self.__name__} plans with the task's model: it is flown by the "
                        "evaluation protocol and the closed-loop diagram (act(obs, batch)), "
                        "not called on observations alone")

    def _warm_start(self, batch) -> np.ndarray:
        """(n, H, k): the last plan shifted by the control steps flown since it was made
        (one when the planner acts every step), its last command held to the horizon; a new
        episode's row holds its current command."""
        n, H = batch.n, self.horizon_steps
        held = np.repeat(batch.WS[:, None, _COMMAND][:, :, self._tuned], H, axis=1)
        if self._plan is None or self._plan.shape[0] != n:
            return held
        ahead = np.clip(np.arange(H)[None, :] + (batch.steps - self._steps)[:, None], 0, H - 1)
        plan = np.take_along_axis(self._plan, ahead[:, :, None], axis=1)
        fresh = batch.steps <= self._steps  # a row that began a new episode
        plan[fresh] = held[fresh]
        return plan

    def planned(self, batch) -> np.ndarray:
        """The command each row's last plan holds for now, a step or more after it was made,
        (n, k) in [-1, 1], without planning anew (a row in a new episode since, or with no
        plan, holds its current command): the planner replanning every few control steps,
        its plan flown open loop in between (what a DAgger round with ``label_every`` > 1
        flies in its first round)."""
        return self._warm_start(batch)[:, 0].astype(np.float32)

    def _objectives(self, batch, candidates: np.ndarray, gust) -> np.ndarray:
        const = batch.const
        if self._planned is not None:  # the task's constants, reweighed or coarser
            const = const.copy()
            const[self._planned[0]] = self._planned[1]
        returns, ended = sequence_returns(batch.WS, batch.steps, const, candidates, gust)
        # a failure costs at least a full horizon at the failure cost, whatever the step
        # count (the task's terminal cost ends at its horizon; a closed-loop sweep goes on)
        failed = ended < self.horizon_steps
        return returns - failed * self.planning.failure_step_cost * self.horizon_steps

    def act(self, obs, batch) -> np.ndarray:
        """The first command of each row's plan, (n, k) in [-1, 1], from the batch's rows
        as they are now (not changed)."""
        n, H, k, K = batch.n, self.horizon_steps, self.k, self.samples
        gust = batch.info[:, _GUST].copy() if batch.gusts.shape[1] else None
        mean = self._warm_start(batch)
        spread = np.full_like(mean, self.noise)
        fixed = np.broadcast_to(self.fixed[None, :, None, :], (n, len(self.fixed), H, k))
        n_random = K - len(self.fixed) - 1
        for _ in range(self.iterations):
            eps = self.rng.standard_normal((n, n_random, H, k)) * spread[:, None]
            candidates = np.concatenate([mean[:, None], fixed,
                                         np.clip(mean[:, None] + eps, -1.0, 1.0)], axis=1)
            J = self._objectives(batch, candidates, gust)
            best = np.argmax(J, axis=1)
            if self.method == "mppi":
                span = np.maximum(J.max(axis=1) - np.median(J, axis=1), 1e-12)
                w = np.exp((J - J.max(axis=1, keepdims=True))
                           / (self.temperature * span[:, None]))
                w /= w.sum(axis=1, keepdims=True)
                mean = np.einsum("nK,nKhk->nhk", w, candidates)
            else:
                top = np.argsort(-J, axis=1)[:, :max(2, round(self.elite * K))]
                elites = np.take_along_axis(candidates, top[:, :, None, None], axis=1)
                mean = elites.mean(axis=1)
                spread = np.maximum(elites.std(axis=1), 0.02)
        # the applied plan: the weighted mean, unless a candidate that was flown scored
        # better (the mean itself was not flown)
        flown_best = candidates[np.arange(n), best]
        self._plan = self._choose(batch, mean, flown_best, J[np.arange(n), best], gust)
        self._steps = batch.steps.copy()
        return self._plan[:, 0].astype(np.float32)

    def _choose(self, batch, mean, flown_best, best_J, gust) -> np.ndarray:
        """Of the averaged plan and the best flown candidate, the one that scores better."""
        J_mean = self._objectives(batch, mean[:, None], gust)[:, 0]
        keep_mean = J_mean >= best_J
        return np.where(keep_mean[:, None, None], mean, flown_best)


def aimed_name(objective: dict, prediction_substeps: int | None = None) -> str:
    """The name of the MPC aimed by ``objective`` and predicting with
    ``prediction_substeps`` RK4 steps a control interval (None: the task's own):
    mpc-pitch30 for {"pitch_weight": 30}, mpc-pitch30-rk5 with 5 steps; "mpc" for neither."""
    parts = [f"{k.removesuffix('_weight')}{v:g}" for k, v in objective.items()]
    if prediction_substeps is not None:
        parts.append(f"rk{prediction_substeps}")
    return "-".join(["mpc", *parts])


def _planned_constants(config: EnvConfig, planning: EnvConfig, objective: dict,
                       substeps: int | None) -> tuple[np.ndarray, np.ndarray] | None:
    """The packed constants the planner's prediction sets over the task's (their indices,
    their values): the objective's reward weights, and for a coarser prediction the RK4
    step, the steps an interval and the actuator's decay a step of the task of that step
    (None: the task's own constants). ``substeps`` None: the task's own step."""
    names, values = [], []
    if objective:
        names += _WEIGHTS
        values += [getattr(planning, k) for k in _WEIGHTS]
    if substeps is not None:
        coarse = replace(config, max_substep=config.control_dt / substeps).const_array()
        names += _STEP
        values += [coarse[getattr(CONST.at, k)] for k in _STEP]
    if not names:
        return None
    return np.array([getattr(CONST.at, k) for k in names]), np.array(values, dtype=float)


def _objective(objective, env_id: str, env_kwargs: dict,
               config: EnvConfig) -> tuple[dict, EnvConfig]:
    """``objective`` checked (a mapping of :data:`OBJECTIVE_KEYS` to values the task accepts
    for them; one line otherwise) and the task's ``config`` with it: ({}, config) for None."""
    if objective is None:
        return {}, config
    if not isinstance(objective, dict) or not objective:
        raise ParameterError("objective", objective, "a non-empty mapping of "
                             + ", ".join(OBJECTIVE_KEYS) + ", or None")
    for key in objective:
        if key not in OBJECTIVE_KEYS:
            raise ParameterError("objective", key, "one of " + ", ".join(OBJECTIVE_KEYS))
    try:  # the task's own ranges
        planning = EnvConfig.from_kwargs(**semi_active_kwargs(env_id, **{**env_kwargs,
                                                                       **objective}))
    except (TypeError, ValueError) as err:
        raise ParameterError("objective", objective, "reward weights the task accepts ("
                             + str(err).splitlines()[0] + ")") from None
    return dict(objective), planning
