"""The evaluation protocol: any policy, the same seeded scenarios, the same metrics.

A policy is an object (:mod:`nes_env.envs.policy`): a passive NES (``NESParams``), a
design policy, a batch callable ``obs -> action`` for the semi-active task (a classical
law, a loaded model), or a :class:`~nes_env.envs.policy.ResolvedPolicy`; names and files
(a named configuration, a run folder, a model zip) are resolved first by
:func:`baselines.resolve_policy`. Passive NES are flown as batched episodes, active
policies through the vector env of the semi-active task (:mod:`nes_env.evaluation.rollouts`);
both score an episode with the task's own reward and record its energy account, so the
numbers are comparable. The metrics are defined in :mod:`nes_env.evaluation.metrics`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from nes_env.envs import DESIGN_ID, SEMI_ACTIVE_ID, design_kwargs
from nes_env.envs.policy import DesignPolicy, as_policy
from nes_env.params import NESParams

from .metrics import EpisodeResult, aggregate, episode_metrics
from .rollouts import Rollout, passive_rollouts, policy_rollouts
from .suites import Scenario, load_suite

__all__ = [
    "DesignPolicy",
    "EpisodeResult",
    "Evaluation",
    "Rollout",
    "design_choices",
    "evaluate",
    "evaluation_of",
    "fly",
    "passive_rollouts",
    "policy_rollouts",
    "record_evaluations",
]


@dataclass
class Evaluation:
    policy: str
    suite: str
    suite_version: int
    episodes: list[EpisodeResult]
    aggregate: dict[str, Any] = field(default_factory=dict)
    rollouts: list[Rollout] | None = field(default=None, repr=False, compare=False)
    kind: str = "semi-active"  # "passive", "design" or "semi-active"
    note: str = ""             # what was assumed to evaluate the policy
    env_id: str | None = None  # the task it was flown in, and its keywords (the suite's
    env_kwargs: dict = field(default_factory=dict)  # per-scenario ones come on top)

    def as_dict(self) -> dict[str, Any]:
        return {"policy": self.policy, "kind": self.kind, "suite": self.suite,
                "suite_version": self.suite_version, "note": self.note,
                "env_id": self.env_id, "env_kwargs": _jsonable(self.env_kwargs),
                "episodes": [asdict(e) for e in self.episodes], "aggregate": self.aggregate}

    def record(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write every evaluated episode as a rerun recording into one ``.rrd`` file."""
        return record_evaluations(path, [self], overwrite=overwrite)

    def record_into(self, recorder) -> None:
        """Send every evaluated episode to an open :class:`~nes_env.recording.RrdRecorder`."""
        for ep in self.episode_data():
            recorder.record(ep)

    def episode_data(self) -> list:
        """Each evaluated episode as :class:`~nes_env.recording.episode.EpisodeData`
        (recording id ``{policy}-{scenario}-seed-{seed}``)."""
        from nes_env.recording.episode import episode_from_rollout

        if self.rollouts is None:
            raise ValueError("this evaluation kept no rollouts: evaluate(..., keep_rollouts=True)")
        return [episode_from_rollout(r, f"{self.policy}-{r.scenario.name}-seed-{r.scenario.seed}",
                                     {"episode": k, "policy": self.policy})
                for k, r in enumerate(self.rollouts)]


def _jsonable(value):
    """Keyword values as JSON has them (tuples as lists)."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def record_evaluations(path: str | Path, evaluations: Sequence[Evaluation], *,
                       overwrite: bool = False) -> Path:
    """One ``.rrd`` file with every episode of several evaluations (same scenarios) and,
    with more than one, a comparison of each scenario: the policies' episodes side by
    side in one layout (recording ids ``compare-{scenario}-seed-{seed}``)."""
    from nes_env.recording import RrdRecorder

    data = [ev.episode_data() for ev in evaluations]  # made once, recorded and compared
    with RrdRecorder(path, overwrite=overwrite) as rec:
        for episodes in data:
            for ep in episodes:
                rec.record(ep)
        if len(evaluations) > 1:
            for k, r in enumerate(evaluations[0].rollouts):
                sc = r.scenario
                episodes = {ev.policy: eps[k] for ev, eps in zip(evaluations, data, strict=True)}
                rec.record_comparison(f"compare-{sc.name}-seed-{sc.seed}",
                                      f"{' vs '.join(episodes)} · {sc.name} · seed {sc.seed}"
                                      f" · U = {r.start.speed:g} m/s", episodes)
    return Path(path)


def design_choices(policy: DesignPolicy, scenarios: Sequence[Scenario],
                   env_kwargs: dict | None = None, env_id: str = DESIGN_ID) -> list[NESParams]:
    """The NES the design policy picks for each scenario (its flight condition as observed
    by the design env ``env_id``, reset with the scenario's seed and options)."""
    from nes_env.envs.design import DEVICE_KEYWORDS, AirfoilNESDesignEnv

    envs: dict[tuple, AirfoilNESDesignEnv] = {}
    obs, owners = [], []
    for sc in scenarios:
        key = repr(sorted(sc.env_kwargs().items()))
        if key not in envs:  # the design is passive: a scenario's sensor noise does not apply
            kwargs = {k: v for k, v in {**(env_kwargs or {}), **sc.env_kwargs()}.items()
                      if k not in DEVICE_KEYWORDS}
            envs[key] = AirfoilNESDesignEnv(**design_kwargs(env_id, **kwargs))
        obs.append(envs[key].reset(seed=sc.seed, options=sc.options())[0])
        owners.append(envs[key])
    k = owners[0].action_space.shape[0]
    actions = np.broadcast_to(np.asarray(policy(np.array(obs)), dtype=np.float64),
                              (len(scenarios), k))
    return [env.design_from_action(a) for env, a in zip(owners, actions, strict=True)]


def _design_env_kwargs(env_kwargs: dict | None) -> dict:
    """The EnvConfig part of design-env keyword arguments (for the passive rollouts)."""
    from nes_env.envs.design import DESIGN_ONLY_KEYWORDS

    return {k: v for k, v in (env_kwargs or {}).items() if k not in DESIGN_ONLY_KEYWORDS}


def fly(policy, scenarios: Sequence[Scenario], *, env_kwargs: dict | None = None,
        env_id: str | None = None) -> list[Rollout]:
    """The episodes of ``policy`` (a policy object) on ``scenarios`` (any list: a suite's,
    or scenarios made for a sweep), flown as :func:`evaluate` flies a suite's."""
    resolved = as_policy(policy)
    kwargs = resolved.task_keywords(env_kwargs)
    if resolved.kind == "passive":
        return passive_rollouts(resolved.policy, scenarios, env_kwargs)
    if resolved.kind == "design":
        designs = design_choices(resolved.policy, scenarios, kwargs,
                                 env_id or resolved.env_id)
        return passive_rollouts(designs, scenarios, _design_env_kwargs(kwargs))
    return policy_rollouts(resolved.policy, scenarios, kwargs, env_id or resolved.env_id)


def evaluate(policy, suite: str = "test", *, suite_path: str | Path | None = None,
             env_kwargs: dict | None = None, env_id: str | None = None,
             name: str | None = None, keep_rollouts: bool = False) -> Evaluation:
    """Evaluate ``policy`` on every scenario of ``suite``: per-episode metrics and aggregates.

    ``policy``: a policy object (:func:`~nes_env.envs.policy.as_policy`). Active policies
    act in the semi-active task ``env_id`` (default: the policy's own — a run's, a law's —
    else the current id) with the policy's keywords updated by ``env_kwargs``;
    ``keep_rollouts=True`` keeps the responses (for :meth:`Evaluation.record`)."""
    resolved = as_policy(policy)
    scenarios, version = load_suite(suite, suite_path)
    kwargs = resolved.task_keywords(env_kwargs)
    rollouts = fly(resolved, scenarios, env_kwargs=env_kwargs, env_id=env_id)
    flown_in = {"passive": (SEMI_ACTIVE_ID, dict(env_kwargs or {})),
                "design": (env_id or resolved.env_id, kwargs)}.get(
        resolved.kind, (env_id or resolved.env_id, kwargs))
    return evaluation_of(rollouts, name or resolved.name, suite, version, kind=resolved.kind,
                         keep_rollouts=keep_rollouts, note=resolved.note, env_id=flown_in[0],
                         env_kwargs=flown_in[1])


def evaluation_of(rollouts: Sequence[Rollout], name: str, suite: str, suite_version: int, *,
                  kind: str, keep_rollouts: bool = False, note: str = "",
                  env_id: str | None = None, env_kwargs: dict | None = None) -> Evaluation:
    """The Evaluation of flown rollouts (one per scenario of ``suite``): each episode's
    metrics and their aggregate — for what is not a policy, e.g. a per-scenario optimum."""
    episodes = [episode_metrics(r) for r in rollouts]
    return Evaluation(name, suite, suite_version, episodes, aggregate(episodes),
                      list(rollouts) if keep_rollouts else None, kind=kind, note=note,
                      env_id=env_id, env_kwargs=dict(env_kwargs or {}))
