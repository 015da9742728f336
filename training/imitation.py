"""Imitation of a planning teacher before RL: behaviour cloning, then DAgger.

The model-predictive controller (:mod:`baselines.mpc`) holds pitch an order of magnitude
lower than PPO learns to from the reward alone; it plans with the task's model and the
whole state, which a deployed policy does not have. Its actions can be taught to the
agent's own network, which then acts on what the env observes in one forward pass:

- round 0, behaviour cloning: the teacher flies ``envs`` training episodes side by side
  (the run's env, its random resets) for ``steps`` control steps; every (observation,
  teacher action) pair is kept;
- rounds 1 …: DAgger (Ross, Gordon & Bagnell 2011): the *student* flies, the teacher labels
  every state the student visits with the action it would take there, the pairs are added
  to the data. A cloned policy drifts into states its teacher never visited, and there it
  has nothing to copy; DAgger collects exactly those;
- ``label_every`` > 1: the teacher labels every that many control steps of each row, and
  in round 0 flies its last plan open loop in between (``MPCController.planned``). The
  rows' successive states are nearly alike; at the same teacher time (its cost is per
  labelled state) ``label_every`` times the rows give as many labels from as many times the
  episodes;
- ``edge_envs`` of the ``envs`` rows may fly their episodes at other speeds,
  ``edge_speed_range``, each group of rows its own vector env and teacher: teaching weighted
  to the edge of the envelope, where the students lose the wings the MPC holds, without
  changing the run's env (the student is still evaluated and fine-tuned in it); and for
  longer, ``edge_episode_steps`` control steps an episode instead of the run's time limit,
  and in other air or with other sensors, ``edge_env_kwargs`` (env keywords added to the
  run's for those rows alone: e.g. Dryden turbulence where the stress suite flies it).
  A row flies on across rounds (each round is ``steps`` of every row's flight, an episode
  reset when it ends), so edge episodes of 2000 steps and rounds of 1000 teach the second
  ten seconds of a 20 s flight in every other round, at no more labels (in calm air the
  students lose most of the stress suite's 20 s flights at its top speeds after their
  tenth second, which 10 s episodes never reach);
- after each round the student's Gaussian mean is fitted to all pairs so far (squared error
  of the clipped mean, Adam, ``epochs`` passes in shuffled minibatches, at a constant rate
  or annealed to 0 over the fit, ``lr_schedule``), its input scaling
  (:class:`~nes_env.sb3.features.Standardized`) set once from round 0's observations
  (``inputs: raw`` feeds the env's observation as it is: an ablation; ``inputs: symlog``
  feeds the standardised entries and their signed logarithm,
  :class:`~nes_env.sb3.features.SymlogStandardized`, so that the small residual motions
  are inputs of order one); ``settled_weight`` weighs the pairs of the settled motion
  (``settled_after`` seconds or more after their reset) against the transient's, whose
  larger, less predictable commands otherwise take most of a small network's fit, while the
  RMS pitch a suite scores is the settled motion's (the fine-tuning's cloning steps weigh
  every pair alike).

The teacher knows more than the student (the state of its own plan; the gust velocity now
where there is one) and is used only in training: the student is a plain policy of the run's
env and is evaluated, recorded and fine-tuned (PPO, the run's remaining steps) as any other.
Fine-tuning may keep the teacher near (:class:`training.callbacks.TaughtFineTuning`): PPO
first fits its critic alone for ``critic_warmup`` rollouts, the taught actor frozen (an
untrained critic's advantages otherwise pull the actor off what it was taught), and after
each of its updates takes ``cloning_steps`` minibatch steps of the same cloning loss on
the teacher's pairs (the auxiliary phase of phasic policy gradient, Cobbe et al. 2021).
A student fitted to the pooled pairs of several taught runs (``pairs_from``,
:func:`distil`) flies states none of its sources' students flew; ``dagger_rounds`` more
rounds label those: the pooled student flies, the teacher labels, all pairs so far (the
pool's and the new) are fitted again, as in rounds 1 … above.
Every draw is seeded by the run's seed, torch runs on the run's fixed thread count: the same
command gives the same student.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import NamedTuple

import numpy as np

from nes_env.params import ParameterError, check_count, check_value
from nes_env.tasks.config import RANGES, EnvConfig, check_range

__all__ = ["IMITATION_DEFAULTS", "QUICK_IMITATION", "Imitation", "Teaching", "actor_parameters",
           "cloning_loss", "fit_rates", "imitate", "pair_weights", "quick_imitation"]

TEACHERS = ("mpc",)
# raw: the env's observation as it is (an ablation); symlog: the standardised entries and
# their signed logarithm (nes_env.sb3.features.SymlogStandardized)
INPUTS = ("standardized", "symlog", "raw")
# constant: every minibatch step of a round's fit at learning_rate; cosine: annealed from it
# to 0 along a half cosine over the fit's steps (Loshchilov & Hutter 2017, no restarts)
LR_SCHEDULES = ("constant", "cosine")
# the counts' ranges bound the data a run holds (rounds × envs × ⌈steps / label_every⌉ pairs)
_COUNTS = {"rounds": (1, 50), "dagger_rounds": (0, 50), "envs": (1, 1024),
           "steps": (1, 100_000),
           "epochs": (1, 1000), "batch_size": (1, 65_536), "critic_warmup": (0, 100_000),
           "cloning_steps": (0, 10_000), "label_every": (1, 100)}
# what --quick flies instead (an end-to-end smoke run of seconds)
QUICK_IMITATION = {"rounds": 2, "envs": 4, "steps": 25, "epochs": 2,
                   "teacher_kwargs": {"samples": 16, "horizon": 0.1}}
# and the caps in a smoke run: a warm-up of 2 rollouts, 4 cloning steps, 1 edge row of its 4
QUICK_CAPS = {"critic_warmup": 2, "cloning_steps": 4, "edge_envs": 1}


def quick_imitation(imitation: dict) -> dict:
    """What ``--quick`` teaches in place of a variant's ``imitation`` mapping: for a pooled
    fit (``pairs_from``), no flight and a short fit (with ``dagger_rounds``, one round of
    the smoke flight below after it); else a smoke run of a few pairs, a small teacher
    (its other keywords, the objective and the prediction, kept) and a short warm-up.
    Checked later by :meth:`Imitation.from_dict`."""
    teacher = imitation.get("teacher_kwargs") or {}
    if isinstance(teacher, dict):  # (else refused by from_dict, in one line)
        teacher = {**teacher, **QUICK_IMITATION["teacher_kwargs"]}
    # (a value that is not a count is left for from_dict to refuse, naming its key)
    caps = {k: min(v, cap) if isinstance(v := imitation.get(k, 0), int) else v
            for k, cap in QUICK_CAPS.items()}
    if imitation.get("pairs_from") is not None:  # no flight, or one DAgger round of a few
        if not imitation.get("dagger_rounds"):
            return {**imitation, "epochs": QUICK_IMITATION["epochs"],
                    **{k: v for k, v in caps.items() if k != "edge_envs"}}
        flight = {k: v for k, v in QUICK_IMITATION.items() if k != "rounds"}
        return {**imitation, **flight, "dagger_rounds": 1, "teacher_kwargs": teacher, **caps}
    return {**imitation, **QUICK_IMITATION, "teacher_kwargs": teacher, **caps}


MAX_PAIRS = 4_000_000  # labelled pairs at most (~200 MB of float32 observations)


@dataclass(frozen=True)
class Imitation:
    """What :func:`imitate` does (the ``imitation`` key of a train.py variant; module doc).
    ``teacher_kwargs``: keywords of the teacher (MPCController: samples, horizon, …).
    ``critic_warmup`` (PPO rollouts with the actor frozen) and ``cloning_steps``
    (minibatches of ``batch_size`` pairs after each PPO update, at PPO's learning rate)
    shape the fine-tuning that follows, if the run has RL steps; 0 and 0: plain PPO.
    ``edge_envs`` of the ``envs`` rows fly at speeds ~ U(``edge_speed_range``) [m/s]
    instead of the run's ``speed_range`` (0: none; the range then must not be given), in
    episodes of ``edge_episode_steps`` control steps (None: the run's time limit; the
    terminal cost then counts to them, as the evaluation's longer scenarios do), with the
    env keywords ``edge_env_kwargs`` on top of the run's (None: the run's; the speeds and
    the episode length have their own keys and are refused there). ``settled_weight``
    weighs the pairs labelled ``settled_after`` seconds or more after their episode's reset
    in the cloning loss, against 1 for the transient's before it (1: every pair alike, the
    loss as before bit for bit). ``label_every``: the teacher labels every that many control
    steps of each row's flight (1: every step; the rows fly every step). ``lr_schedule``:
    each round's fit at ``learning_rate`` throughout ("constant") or annealed from it to 0
    along a half cosine over the fit's minibatch steps ("cosine": at a constant rate a
    taught run's fit stops at a floor of its own, which the annealing lowers).
    ``pairs_from``: taught run or experiment folders whose kept pairs
    (``imitation/pairs.npz``) are pooled instead of flying a teacher: the student is fitted
    once, afresh, to all of them (:func:`distil`); the flight's keys (``rounds``, ``envs``,
    ``steps``, ``label_every``, the edge rows, ``teacher_kwargs``) are then refused, unless
    ``dagger_rounds`` > 0: that many DAgger rounds of that flight follow the pooled fit
    (the pooled student flies first; ``rounds`` is still refused: it counts a teaching's
    own rounds, round 0 its teacher's flight)."""

    teacher: str = "mpc"
    rounds: int = 4
    dagger_rounds: int = 0
    envs: int = 32
    steps: int = 1000
    epochs: int = 30
    batch_size: int = 256
    learning_rate: float = 1e-3
    lr_schedule: str = "constant"
    inputs: str = "standardized"
    critic_warmup: int = 0
    cloning_steps: int = 0
    edge_envs: int = 0
    edge_speed_range: tuple | None = None
    edge_episode_steps: int | None = None
    edge_env_kwargs: tuple | None = None
    settled_weight: float = 1.0
    settled_after: float = 2.0
    label_every: int = 1
    pairs_from: tuple | None = None
    teacher_kwargs: tuple = ()

    @classmethod
    def from_dict(cls, d: dict) -> Imitation:
        """Checked keywords (unknown keys, counts out of range, a bad rate: one line)."""
        if not isinstance(d, dict):
            raise ParameterError("imitation", d, "a mapping of " + ", ".join(IMITATION_DEFAULTS))
        unknown = sorted(set(d) - set(IMITATION_DEFAULTS) - {"teacher_kwargs"})
        if unknown:
            raise ParameterError("imitation", unknown[0], "one of " + ", ".join(
                [*IMITATION_DEFAULTS, "teacher_kwargs"]))
        out = {**IMITATION_DEFAULTS, **{k: v for k, v in d.items() if k != "teacher_kwargs"}}
        out["edge_env_kwargs"] = _edge_env_kwargs(out["edge_env_kwargs"], out["edge_envs"])
        out["pairs_from"] = _pairs_from(out["pairs_from"])
        if out["teacher"] not in TEACHERS:
            raise ParameterError("imitation.teacher", out["teacher"], "one of "
                                 + ", ".join(TEACHERS))
        if out["inputs"] not in INPUTS:
            raise ParameterError("imitation.inputs", out["inputs"], "one of "
                                 + ", ".join(INPUTS))
        if out["lr_schedule"] not in LR_SCHEDULES:
            raise ParameterError("imitation.lr_schedule", out["lr_schedule"], "one of "
                                 + ", ".join(LR_SCHEDULES))
        for key, (low, high) in _COUNTS.items():
            out[key] = check_count(f"imitation.{key}", out[key], low, high)
        flights = "rounds" if out["pairs_from"] is None else "dagger_rounds"
        pairs = out[flights] * out["envs"] * -(-out["steps"] // out["label_every"])
        if pairs > MAX_PAIRS:
            raise ParameterError("imitation", f"{flights} × envs × ⌈steps / label_every⌉ = "
                                 f"{pairs}", f"at most {MAX_PAIRS}")
        out["learning_rate"] = check_value("imitation.learning_rate", out["learning_rate"],
                                           low=1e-6, high=1.0)
        out["settled_weight"] = check_value("imitation.settled_weight", out["settled_weight"],
                                            low=1e-3, high=1e3)
        out["settled_after"] = check_value("imitation.settled_after", out["settled_after"],
                                           low=0.0, high=1e3, unit="s")
        out["edge_envs"] = check_count("imitation.edge_envs", out["edge_envs"], 0,
                                       out["envs"] - 1)
        edge = out["edge_speed_range"]
        if (edge is None) != (out["edge_envs"] == 0):
            raise ParameterError("imitation.edge_speed_range", edge, "a pair (low, high) of "
                                 "speeds [m/s] given with edge_envs > 0, and only then")
        if edge is not None:
            out["edge_speed_range"] = check_range("imitation.edge_speed_range", edge,
                                                  RANGES["speed_range"])
        if out["edge_episode_steps"] is not None:
            if edge is None:
                raise ParameterError("imitation.edge_episode_steps", out["edge_episode_steps"],
                                     "None unless edge_envs > 0")
            out["edge_episode_steps"] = check_count("imitation.edge_episode_steps",
                                                    out["edge_episode_steps"], 1, 100_000)
        if out["pairs_from"] is None and out["dagger_rounds"]:
            raise ParameterError("imitation.dagger_rounds", out["dagger_rounds"],
                                 "0 unless pairs_from is given (the rounds after a pooled "
                                 "fit; a teaching's own are imitation.rounds)")
        if out["pairs_from"] is not None and not out["dagger_rounds"]:
            # no teacher flies: its flight's keys mean nothing
            flown = [k for k in FLIGHT_KEYS if out[k] != IMITATION_DEFAULTS[k]]
            if flown or d.get("teacher_kwargs"):
                key = flown[0] if flown else "teacher_kwargs"
                raise ParameterError(f"imitation.{key}", out.get(key, d.get(key)),
                                     "not given with pairs_from (no teacher flies: the "
                                     "student is fitted to the pooled pairs), unless "
                                     "dagger_rounds > 0")
            return cls(**out)
        if out["pairs_from"] is not None and out["rounds"] != IMITATION_DEFAULTS["rounds"]:
            raise ParameterError("imitation.rounds", out["rounds"], "not given with "
                                 "pairs_from (the rounds after the pooled fit are "
                                 "imitation.dagger_rounds)")
        kwargs = _teacher_kwargs(d.get("teacher_kwargs") or {})
        return cls(**out, teacher_kwargs=tuple(sorted(kwargs.items())))

    def as_dict(self) -> dict:
        out = {**asdict(self), "teacher_kwargs": dict(self.teacher_kwargs)}
        if self.edge_speed_range is not None:
            out["edge_speed_range"] = list(self.edge_speed_range)
        if self.edge_env_kwargs is not None:
            out["edge_env_kwargs"] = dict(self.edge_env_kwargs)
        if self.pairs_from is not None:
            out["pairs_from"] = list(self.pairs_from)
        return out

    def groups(self, env_kwargs: dict) -> list[tuple[int, dict, int | None]]:
        """The teaching rows' groups: (rows, env keywords, episode length in control steps
        or None for the registered time limit), the run's own first."""
        if not self.edge_envs:
            return [(self.envs, env_kwargs, None)]
        edge = {**env_kwargs, "speed_range": list(self.edge_speed_range),
                **dict(self.edge_env_kwargs or ())}
        if self.edge_episode_steps is not None:  # the terminal cost counts to its end
            edge["horizon_steps"] = self.edge_episode_steps
        return [(self.envs - self.edge_envs, env_kwargs, None),
                (self.edge_envs, edge, self.edge_episode_steps)]


# the teacher's keywords the run sets itself (its task and its seed's)
_TEACHER_OWN = ("env_id", "env_kwargs", "seed")


def _teacher_kwargs(kwargs) -> dict:
    """``teacher_kwargs`` checked by the MPC's own rules (a mapping of its keywords, but for
    the task and the seed, which are the run's), at construction: one line otherwise."""
    if not isinstance(kwargs, dict):
        raise ParameterError("imitation.teacher_kwargs", kwargs, "a mapping")
    for key in _TEACHER_OWN:
        if key in kwargs:
            raise ParameterError("imitation.teacher_kwargs", key, "a keyword of the MPC "
                                 "other than " + ", ".join(_TEACHER_OWN) + " (the run's)")
    from baselines.mpc import MPCController

    try:
        MPCController(**kwargs)
    except (TypeError, ValueError) as err:
        raise ParameterError("imitation.teacher_kwargs", kwargs, "keywords the MPC accepts ("
                             + str(err).splitlines()[0] + ")") from None
    return kwargs


# env keywords the edge rows cannot be given in edge_env_kwargs: they have their own keys
_EDGE_OWN = {"speed_range": "edge_speed_range", "horizon_steps": "edge_episode_steps"}


def _edge_env_kwargs(value, edge_envs: int) -> tuple | None:
    """``edge_env_kwargs`` checked (a mapping of env keywords, given with edge rows only,
    every keyword and value the env's; one line otherwise) and frozen as sorted items."""
    if value is None:
        return None
    if not isinstance(value, dict) or not value:
        raise ParameterError("imitation.edge_env_kwargs", value, "a non-empty mapping of "
                             "env keywords, or None")
    if edge_envs == 0:
        raise ParameterError("imitation.edge_env_kwargs", value, "None unless edge_envs > 0")
    for key, own in _EDGE_OWN.items():
        if key in value:
            raise ParameterError("imitation.edge_env_kwargs", key,
                                 f"an env keyword other than {key} (its key: imitation.{own})")
    from baselines.configs import env_keywords

    try:  # the env's own checks, before any flight
        EnvConfig(**env_keywords(value))
    except (TypeError, ValueError) as err:
        raise ParameterError("imitation.edge_env_kwargs", value,
                             f"env keywords the env accepts ({str(err).splitlines()[0]})") \
            from None
    return tuple(sorted(value.items()))


# the keys of ``imitation`` and their defaults (the dataclass's, stated once)
IMITATION_DEFAULTS = {f.name: f.default for f in fields(Imitation) if f.name != "teacher_kwargs"}
# the keys of the teacher's flight: refused (away from their defaults) with pairs_from
FLIGHT_KEYS = ("teacher", "rounds", "envs", "steps", "label_every", "edge_envs",
               "edge_speed_range", "edge_episode_steps", "edge_env_kwargs")
MAX_SOURCES = 64  # taught runs pooled at most (each of up to MAX_PAIRS pairs: bounded below)


def _pairs_from(value) -> tuple | None:
    """``pairs_from`` checked for form (None, or 1 to MAX_SOURCES folder paths) and frozen;
    whether the folders are taught runs of this run's task is :func:`pooled_pairs`'s."""
    if value is None:
        return None
    if isinstance(value, str | Path):
        value = [value]
    if (not isinstance(value, list | tuple) or not 1 <= len(value) <= MAX_SOURCES
            or not all(isinstance(v, str | Path) and str(v) for v in value)):
        raise ParameterError("imitation.pairs_from", value, f"None, or a list of 1 to "
                             f"{MAX_SOURCES} taught run or experiment folders")
    return tuple(str(v) for v in value)


def _teacher(spec: Imitation, env_id: str, env_kwargs: dict, seed: int):
    from baselines.mpc import MPCController

    return MPCController(env_id=env_id, env_kwargs=env_kwargs, seed=seed % 2**32,
                         **dict(spec.teacher_kwargs))


class Teaching(NamedTuple):
    """What :func:`imitate` leaves: a row per round and every (input, label) pair taught."""

    rows: list
    observations: np.ndarray  # (pairs, n_inputs) float32, as the student is fed them
    actions: np.ndarray       # (pairs, n_actions) float32, the teacher's labels
    since_reset: np.ndarray   # (pairs,) float64 [s], each pair's time since its reset


def actor_parameters(policy) -> list:
    """The parameters of an SB3 ActorCriticPolicy's Gaussian mean: what is taught (the
    critic and the exploration noise are left to RL)."""
    return [*policy.pi_features_extractor.parameters(),
            *policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]


def cloning_loss(policy, observations, labels, weights=None):
    """The squared error of the policy's clipped Gaussian mean against the labels (tensors),
    averaged over the pairs, or weighted by ``weights`` (one a pair) if given."""
    features = policy.extract_features(observations, policy.pi_features_extractor)
    mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
    error = (mean.clamp(-1.0, 1.0) - labels) ** 2
    if weights is None:
        return error.mean()
    return (error.mean(dim=1) * weights).sum() / weights.sum()


def pair_weights(spec: Imitation, since_reset: np.ndarray) -> np.ndarray | None:
    """Each pair's weight in the cloning loss (``settled_weight`` from ``settled_after``
    seconds after its reset, 1 before); None where every pair weighs alike."""
    if spec.settled_weight == 1.0:
        return None
    return np.where(since_reset >= spec.settled_after, spec.settled_weight, 1.0
                    ).astype(np.float32)


def fit_rates(spec: Imitation, n_pairs: int) -> np.ndarray | None:
    """The learning rate of each minibatch step of a fit to ``n_pairs`` pairs under
    ``spec.lr_schedule`` (None: constant, Adam's own rate throughout)."""
    if spec.lr_schedule == "constant":
        return None
    steps = spec.epochs * -(-n_pairs // spec.batch_size)
    return spec.learning_rate * 0.5 * (1.0 + np.cos(np.pi * np.arange(steps) / steps))


def _fit(policy, obs, labels, spec: Imitation, generator, weights=None) -> float:
    """``epochs`` passes of Adam on :func:`cloning_loss` in shuffled minibatches (the pairs
    weighted by ``weights`` if given), at :func:`fit_rates`; the mean loss of the last
    pass."""
    import torch as th

    X = th.as_tensor(obs)
    Y = th.as_tensor(labels)
    W = None if weights is None else th.as_tensor(weights)
    opt = th.optim.Adam(actor_parameters(policy), lr=spec.learning_rate)
    policy.set_training_mode(True)
    n = len(X)
    rates = fit_rates(spec, n)
    step = 0
    last = 0.0
    for _ in range(spec.epochs):
        order = th.randperm(n, generator=generator)
        total = 0.0
        for i in range(0, n, spec.batch_size):
            idx = order[i:i + spec.batch_size]
            loss = cloning_loss(policy, X[idx], Y[idx], None if W is None else W[idx])
            opt.zero_grad()
            loss.backward()
            if rates is not None:
                for group in opt.param_groups:
                    group["lr"] = float(rates[step])
            opt.step()
            step += 1
            total += float(loss.detach()) * len(idx)
        last = total / n
    policy.set_training_mode(False)
    return last


def _stacked(stack, obs: np.ndarray, done: np.ndarray) -> np.ndarray:
    """The next stacked observation (VecFrameStack's update: an ended row starts afresh).
    Its info entries only say which rows ended: the terminal observation is not used."""
    infos = [{"terminal_observation": obs[i]} if d else {} for i, d in enumerate(done)]
    return stack.update(obs, done, infos)[0]


# the edge rows' draws (their env's resets, their teacher's sampling) start this far from
# the run's seed, apart from any other seed's run
EDGE_SEED_OFFSET = 100_003
# a pooled student's DAgger flights start this far from the run's seed: apart from those of
# a source taught with the same seed (its round 0 flew those resets)
POOLED_SEED_OFFSET = 200_009


class _Group:
    """Rows of the teaching that fly one env's resets: their native vector env, their own
    teacher (it keeps a plan per row), the student's view of them (stacked or not)."""

    def __init__(self, spec: Imitation, env_id: str, env_kwargs: dict, rows: int, seed: int,
                 frame_stack: int, episode_steps: int | None = None):
        import gymnasium as gym

        self.rows = rows
        self.teacher = _teacher(spec, env_id, env_kwargs, seed)
        limit = {} if episode_steps is None else {"max_episode_steps": episode_steps}
        self.venv = gym.make_vec(env_id, num_envs=rows, vectorization_mode="vector_entry_point",
                                 **env_kwargs, **limit).unwrapped  # the native vector env
        self.obs, _ = self.venv.reset(seed=seed)
        self.stack = None
        if frame_stack > 1:  # the student's memory, as VecFrameStack builds it in training
            from stable_baselines3.common.vec_env.stacked_observations import StackedObservations

            self.stack = StackedObservations(rows, frame_stack,
                                             self.venv.single_observation_space)
            self.seen = self.stack.reset(self.obs)
        else:
            self.seen = self.obs
        self.dt = self.venv.task_batch.config.control_dt  # [s]

    def since_reset(self) -> np.ndarray:
        """Each row's seconds since its reset (the batch's step count: an ended row is reset
        in the step it ends, SB3's autoreset)."""
        return self.venv.task_batch.steps * self.dt

    def step(self, action: np.ndarray) -> int:
        """One control step of the rows; the number that ended by a structural limit."""
        self.obs, _, terminated, truncated, _ = self.venv.step(action)
        if self.stack is not None:  # an ended row was reset in this step (SB3's autoreset)
            self.seen = _stacked(self.stack, self.obs, terminated | truncated)
        else:
            self.seen = self.obs
        return int(terminated.sum())


def imitate(model, spec: Imitation, env_id: str, env_kwargs: dict, seed: int,
            log=None, torch_threads: int = 1, frame_stack: int = 1,
            pooled: Teaching | None = None) -> Teaching:
    """Teach ``model``'s policy (an SB3 ActorCriticPolicy; with a Standardized extractor,
    or a SymlogStandardized one for ``spec.inputs`` "symlog", unless it is "raw")
    the teacher's actions in the task ``env_id`` with ``env_kwargs`` (module doc). The
    student is fed what the model is fed in training: with ``frame_stack`` > 1 its last
    ``frame_stack`` observations, stacked by SB3's own ``StackedObservations`` (what
    ``VecFrameStack`` uses: oldest first, zeros before an episode's first). The teacher
    plans from the rows' exact state whatever the student observes. Returns
    the pairs taught and one row per round: pairs so far, the fit's loss, the student's
    disagreement with the teacher on the round's states, the episodes that ended by a
    structural limit and the seconds it took; ``log(row)`` is called after each round. torch runs on
    ``torch_threads`` threads throughout (set again after every teacher call: the
    planner's parallel kernels reset the OpenMP count torch shares), so the student does
    not depend on the machine's cores. ``pooled``: what :func:`distil` fitted the model to;
    the ``spec.dagger_rounds`` rounds 1 … that follow it are flown by the model from the
    start, their pairs added to the pool's, their flights drawn from the seed
    ``seed + POOLED_SEED_OFFSET``, apart from a taught run of the same seed among the
    sources."""
    import torch as th

    from nes_env.sb3.acting import deterministic_actor
    from nes_env.sb3.features import set_statistics

    flights = int(seed) + (0 if pooled is None else POOLED_SEED_OFFSET)
    groups = [_Group(spec, env_id, kwargs, rows, flights + EDGE_SEED_OFFSET * k, frame_stack,
                     episode_steps)
              for k, (rows, kwargs, episode_steps) in enumerate(spec.groups(env_kwargs))]
    fed = [g.venv.single_observation_space.shape for g in groups]
    if any(shape != fed[0] for shape in fed):  # edge_env_kwargs that change what is fed
        for g in groups:
            g.venv.close()
        raise ParameterError("imitation.edge_env_kwargs", dict(spec.edge_env_kwargs or ()),
                             f"env keywords that keep the run's observation ({fed[0][0]} "
                             f"entries; these give {fed[-1][0]})")
    bounds = np.cumsum([0, *(g.rows for g in groups)])
    seen = np.concatenate([g.seen for g in groups])
    generator = th.Generator().manual_seed(int(seed))
    student = None
    O, A, S, rows = [], [], [], []
    numbered = range(spec.rounds)
    if pooled is not None:  # the pooled student flies first
        O, A, S, rows = ([pooled.observations], [pooled.actions], [pooled.since_reset],
                         list(pooled.rows))
        numbered = range(1, 1 + spec.dagger_rounds)
        th.set_num_threads(torch_threads)
        student = deterministic_actor(model)
    for r in numbered:
        t0 = time.perf_counter()
        labelled = -(-spec.steps // spec.label_every)
        O_r = np.empty((labelled, *seen.shape), dtype=np.float32)
        A_r = np.empty((labelled, spec.envs, groups[0].venv.single_action_space.shape[0]),
                       dtype=np.float32)
        S_r = np.empty((labelled, spec.envs))
        failures = 0
        for t in range(spec.steps):
            if t % spec.label_every == 0:
                label = np.concatenate([g.teacher.act(g.obs, g.venv.task_batch)
                                        for g in groups])
                th.set_num_threads(torch_threads)
                j = t // spec.label_every
                O_r[j], A_r[j] = seen, label
                S_r[j] = np.concatenate([g.since_reset() for g in groups])
                flown = label
            elif student is None:  # the teacher flies its last plan between its labels
                flown = np.concatenate([g.teacher.planned(g.venv.task_batch) for g in groups])
            action = flown if student is None else student(seen)
            for g, lo, hi in zip(groups, bounds[:-1], bounds[1:], strict=True):
                failures += g.step(np.asarray(action[lo:hi], dtype=np.float32))
            seen = np.concatenate([g.seen for g in groups])
        disagreement = None
        if student is not None:
            flat = O_r.reshape(-1, O_r.shape[-1])
            disagreement = float(np.mean((student(flat) - A_r.reshape(len(flat), -1)) ** 2))
        O.append(O_r.reshape(-1, O_r.shape[-1]))
        A.append(A_r.reshape(len(O[-1]), -1))
        S.append(S_r.reshape(-1))
        if r == 0 and spec.inputs != "raw":  # (a pooled fit set them from its sources')
            set_statistics(model.policy, O[0])
        th.set_num_threads(torch_threads)
        loss = _fit(model.policy, np.concatenate(O), np.concatenate(A), spec, generator,
                    pair_weights(spec, np.concatenate(S)))
        student = deterministic_actor(model)
        row = {"round": r, "flown_by": "teacher" if r == 0 else "student",
               "pairs": int(sum(len(o) for o in O)), "loss": loss,
               "disagreement": disagreement, "failures": failures,
               "seconds": round(time.perf_counter() - t0, 1)}
        rows.append(row)
        if log is not None:
            log(row)
    for g in groups:
        g.venv.close()
    return Teaching(rows, np.concatenate(O), np.concatenate(A), np.concatenate(S))


# every pair a taught run was taught (inputs, labels, seconds since the pair's reset), kept in
# its folder: for the cloning steps of a resumed fine-tuning, and to fit a student offline
PAIRS_FILE = "imitation/pairs.npz"


class Pool(NamedTuple):
    """The pairs of several taught runs, pooled (:func:`pooled_pairs`)."""

    observations: np.ndarray  # (pairs, n_inputs) float32, the sources' in order
    actions: np.ndarray       # (pairs, n_actions) float32
    since_reset: np.ndarray   # (pairs,) float64 [s]
    first_flights: np.ndarray  # the rows of observations flown by the teacher (each round 0)
    sources: list             # {"run", "pairs", "sha256"} per source run folder


def _source_runs(folder: Path) -> list[Path]:
    """A ``pairs_from`` entry's run folders: an experiment's seeds in order, or the run."""
    from .rundir import EXPERIMENT_FILE, read_experiment, seed_dir

    try:
        doc = read_experiment(folder)
        return [folder] if doc is None else [seed_dir(folder, int(s)) for s in doc["seeds"]]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ParameterError("imitation.pairs_from", str(folder), f"a run folder or an "
                             f"experiment folder with a readable {EXPERIMENT_FILE} "
                             f"({type(err).__name__})") from None


def pooled_pairs(spec: Imitation, env_id: str, env_kwargs: dict, frame_stack: int,
                 load: bool = True) -> Pool | list[Path]:
    """The pooled pairs of ``spec.pairs_from``: every source a finished teaching of this
    task (the env id, its keywords resolved, the frame stack), by its own teacher, with its
    kept pairs of this task's inputs, at most MAX_PAIRS in all; one line naming the first
    that is not. ``load=False`` checks the sources (their configurations and the pairs'
    shapes only, in a moment: at construction) and returns their run folders."""
    import hashlib
    import io
    import zipfile

    from baselines.configs import env_keywords
    from nes_env.sb3.models import read_run_config

    runs = [run for folder in spec.pairs_from for run in _source_runs(Path(folder))]
    later = spec.dagger_rounds * spec.envs * -(-spec.steps // spec.label_every)  # to come
    if len(set(map(str, runs))) != len(runs):
        raise ParameterError("imitation.pairs_from", list(spec.pairs_from),
                             "distinct taught runs (one is named twice)")
    O, A, S, first, sources, total = [], [], [], [], [], 0
    for run in runs:
        def refuse(why: str, run=run):
            raise ParameterError("imitation.pairs_from", str(run), why) from None

        try:
            cfg = read_run_config(run)
            theirs = cfg.get("imitation")
            theirs = None if theirs is None else Imitation.from_dict(theirs)
            task = (cfg["env_id"], env_keywords(cfg.get("env_kwargs") or {}),
                    cfg.get("frame_stack", 1))
        except (ValueError, KeyError, TypeError) as err:  # RunFolderError: missing, unreadable
            refuse(f"a train.py run folder with a readable config.json ({err})")
        if theirs is None or theirs.pairs_from is not None:
            refuse("a run taught by its teacher (imitation with a teacher's flight)")
        if task != (env_id, env_kwargs, frame_stack):
            refuse(f"a run of this task ({env_id}, this run's env keywords and frame stack "
                   f"{frame_stack})")
        try:  # loaded: the file read once, for its arrays and its digest
            raw = (run / PAIRS_FILE).read_bytes() if load else None
            with np.load(io.BytesIO(raw) if load else run / PAIRS_FILE) as f:
                n, width = f["observations"].shape if load else _npy_shape(f, "observations")
                if load:
                    O.append(f["observations"])
                    A.append(f["actions"])
                    S.append(f["since_reset"])
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as err:
            refuse(f"a finished teaching with its pairs ({PAIRS_FILE}: {type(err).__name__})")
        if sources and sources[0]["inputs"] != width:
            refuse("pairs of the same inputs as the other sources")
        flown = theirs.envs * -(-theirs.steps // theirs.label_every)  # its round 0's
        first.append(np.arange(total, total + min(flown, n)))
        total += n
        if total + later > MAX_PAIRS:
            refuse(f"sources of at most {MAX_PAIRS - later} pairs in all (MAX_PAIRS "
                   f"{MAX_PAIRS}, less the {later} of dagger_rounds)" if later else
                   f"sources of at most {MAX_PAIRS} pairs in all")
        digest = hashlib.sha256(raw).hexdigest() if load else None
        sources.append({"run": str(run), "pairs": int(n), "inputs": int(width),
                        "sha256": digest})
    if not load:
        return runs
    return Pool(np.concatenate(O), np.concatenate(A), np.concatenate(S),
                np.concatenate(first), sources)


def _npy_shape(npz, key: str) -> tuple:
    """The shape of an array of an open .npz file, from its header alone."""
    from numpy.lib import format as npy

    with npz.zip.open(f"{key}.npy") as f:
        read = {(1, 0): npy.read_array_header_1_0,
                (2, 0): npy.read_array_header_2_0}[npy.read_magic(f)]
        return read(f)[0]


def distil(model, spec: Imitation, pool: Pool, seed: int, log=None,
           torch_threads: int = 1) -> Teaching:
    """Fit ``model``'s new policy to the pooled pairs of several taught runs: its input
    scaling from the pairs their teachers flew (each source's round 0), then one fit
    (:func:`_fit`: ``epochs``, the schedule, the settled weighting) of all pairs in shuffled
    minibatches drawn from ``seed``. No teacher flies and no student: the sources' DAgger
    rounds visited the states of their own students, each a different network, so the pool
    covers the mistakes of several; a wider network can fit what one small one could not.
    Returns the pairs fitted and one row (round 0, no flight: ``flown_by`` "pooled")."""
    import torch as th

    from nes_env.sb3.features import set_statistics

    t0 = time.perf_counter()
    th.set_num_threads(torch_threads)
    if spec.inputs != "raw":
        set_statistics(model.policy, pool.observations[pool.first_flights])
    generator = th.Generator().manual_seed(int(seed))
    loss = _fit(model.policy, pool.observations, pool.actions, spec, generator,
                pair_weights(spec, pool.since_reset))
    row = {"round": 0, "flown_by": "pooled", "pairs": len(pool.observations), "loss": loss,
           "disagreement": None, "failures": 0, "seconds": round(time.perf_counter() - t0, 1)}
    if log is not None:
        log(row)
    return Teaching([row], pool.observations, pool.actions, pool.since_reset)
