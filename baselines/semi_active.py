"""Classical semi-active control laws for the NES, as policies of the semi-active task.

A learned controller is judged against the laws of its field. Both laws below switch a
setting between two values from the measured motion of the sink; they act through the same
device as the agent (self-powered in ``AirfoilNES-v1``: what they stiffen is paid from the
store), on the same observation, through the same evaluation protocol.

- ``groundhook``: on-off velocity-based groundhook damping for a vibration absorber
  (Koo, Ahmadian, Setareh & Murray 2004): C_y2 = C_high when v1 (v1 − v2) ≥ 0, else C_low,
  where v1 is the vertical velocity of the wing at the sink (ḣ + d θ̇ cos θ) and v2 that of
  the sink mass (v1 + ẏ2): the damper is hard while it pulls the wing towards rest. The
  cubic stiffness is held. Damping changes take no work: this law needs no power at all.
- ``switched-stiffness``: the state-switched stiffness law (Ramaratnam & Jalili 2006;
  the "state-switched absorber" of Clark 2000): k_n2 = k_high while the sink moves away
  from its rest position (y2 ẏ2 ≥ 0: the spring loads) and k_low while it returns; the
  spring softens at the largest deflection, where the device absorbs ¼ (k_high − k_low)
  y2⁴ per switch, and stiffens near y2 = 0, where that costs almost nothing. The damping is
  held.

The gains of each law are tuned on the train suite with the same search as the passive NES
(:func:`search_law`, differential evolution, provenance saved with the result) and shipped
in ``baselines/configs/{groundhook,switched-stiffness}.json``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

from nes_env.envs import SEMI_ACTIVE_ID, semi_active_kwargs
from nes_env.evaluation.suites import load_suite
from nes_env.params import ParameterError
from nes_env.tasks.config import EnvConfig
from nes_env.tasks.device import settings_of
from nes_env.tasks.observation import observation_layout

__all__ = ["LAWS", "SemiActiveLaw", "law_from_config", "load_law", "search_law"]

# Each law's gains (unit, bounds). The switched setting's two values are searched as the low
# one and the fraction f ∈ [0, 1] of the way from it to the top of its range, so that the
# law keeps its classical form (high ≥ low): gain = low + f (top − low).
LAWS = {
    "groundhook": {"damping_low": ("N s/m", (0.01, 2.0)), "damping_high": ("N s/m", None),
                   "log_stiffness": ("log10 N/m³", (3.0, 6.0))},
    "switched-stiffness": {"log_stiffness_low": ("log10 N/m³", (3.0, 6.0)),
                           "log_stiffness_high": ("log10 N/m³", None),
                           "damping": ("N s/m", (0.01, 2.0))},
}
# What each law reads from the observation (switched-stiffness needs only the NES transducer).
_OBSERVED = {"groundhook": ("theta", "h_dot", "theta_dot", "y2", "y2_dot"),
             "switched-stiffness": ("y2", "y2_dot")}
_SWITCHED = {"groundhook": ("damping_low", "damping_high"),
             "switched-stiffness": ("log_stiffness_low", "log_stiffness_high")}


def _gains_of(law: str, x: np.ndarray) -> dict[str, np.ndarray]:
    """Search variables (low, fraction, held) → the law's gains."""
    low, high = _SWITCHED[law]
    held = next(k for k in LAWS[law] if k not in (low, high))
    top = LAWS[law][low][1][1]
    return {low: x[0], high: x[0] + x[1] * (top - x[0]), held: x[2]}


class SemiActiveLaw:
    """A classical law as a batch policy ``obs (N, n_obs) → actions (N, 2)`` of the
    semi-active task configured by ``env_kwargs`` (both settings tunable, the NES
    observed). ``gains``: each gain a float, or one per row of the batch (a search)."""

    def __init__(self, law: str, gains: dict, env_kwargs: dict | None = None,
                 env_id: str = SEMI_ACTIVE_ID):
        if law not in LAWS:
            raise ParameterError("law", law, "one of " + ", ".join(LAWS))
        missing = sorted(set(LAWS[law]) - set(gains))
        if missing:
            raise ParameterError(missing[0], None, f"a gain of {law}")
        self.law, self.env_id = law, env_id
        self.env_kwargs = dict(env_kwargs or {})
        self.config = EnvConfig.from_kwargs(**semi_active_kwargs(env_id, **self.env_kwargs))
        if self.config.tunable != ("stiffness", "damping") or not self.config.observe_nes:
            raise ParameterError("env_kwargs", self.env_kwargs, "both settings tunable and "
                                 "the NES observed (tunable, observe_nes)")
        self.gains = {k: np.asarray(v, dtype=np.float64) for k, v in gains.items()}
        self._check_gains(gains)
        low, high = _SWITCHED[law]
        if np.any(self.gains[high] < self.gains[low]):
            raise ParameterError(high, gains[high], f"≥ {low} = {gains[low]} (the law's form)")
        self.__name__ = law
        names = [e.name for e in observation_layout(self.config)]
        missing = [k for k in _OBSERVED[law] if k not in names]
        if missing:
            raise ParameterError("env_kwargs", self.env_kwargs, f"an observation with "
                                 f"{', '.join(missing)} for {law} (observation='state')")
        self._col = {k: names.index(k) for k in _OBSERVED[law]}
        c = self.config
        self._scale = {"h_dot": c.plunge_limit * c.rate_reference,
                       "theta_dot": c.pitch_limit * c.rate_reference,
                       "theta": c.pitch_limit, "y2": c.nes_stroke,
                       "y2_dot": c.nes_stroke * c.rate_reference}
        self._d = c.nes_location * c.wing_params().b  # [m]

    def _check_gains(self, given: dict) -> None:
        """Every gain finite and inside what the device can be set to (the task's
        ``damping_range``, ``stiffness_range``): checked now, not at the first action."""
        c = self.config
        spans = {"damping": (c.damping_range, "N s/m"),
                 "log_stiffness": (tuple(np.log10(c.stiffness_range)), "log10 N/m³")}
        for name, value in self.gains.items():
            (lo, hi), unit = spans["damping" if name.startswith("damping") else "log_stiffness"]
            if not (np.all(np.isfinite(value)) and np.all(value >= lo - 1e-12)
                    and np.all(value <= hi + 1e-12)):
                raise ParameterError(name, given[name], f"[{lo:g}, {hi:g}] (what the device "
                                     "can be set to)", unit)

    def _physical(self, obs: np.ndarray, name: str) -> np.ndarray:
        return obs[:, self._col[name]] * self._scale[name]

    def _action(self, log_stiffness, damping, n: int) -> np.ndarray:
        s_k, s_c = settings_of(self.config, 10.0 ** log_stiffness, damping)
        out = np.empty((n, 2), dtype=np.float32)  # float64 → float32 as astype rounds
        out[:, 0], out[:, 1] = s_k, s_c
        return out

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim == 1:
            obs = obs[None]
        n, g = obs.shape[0], self.gains
        for k, v in g.items():  # one gain per row of a search: it must match the batch
            if v.ndim and v.shape not in ((n,), (1,)):
                raise ParameterError(k, v, f"a float or one per row of the batch ({n})")
        y2_dot = self._physical(obs, "y2_dot")
        if self.law == "groundhook":
            v1 = self._physical(obs, "h_dot") + self._d * self._physical(
                obs, "theta_dot") * np.cos(self._physical(obs, "theta"))
            hard = v1 * (v1 - (v1 + y2_dot)) >= 0.0  # v1 (v1 − v2) ≥ 0
            return self._action(g["log_stiffness"],
                                np.where(hard, g["damping_high"], g["damping_low"]), n)
        loading = self._physical(obs, "y2") * y2_dot >= 0.0
        return self._action(np.where(loading, g["log_stiffness_high"], g["log_stiffness_low"]),
                            g["damping"], n)


def law_from_config(doc: dict) -> SemiActiveLaw:
    """The law a configuration file describes ({"law", "gains", "env_kwargs", "env_id"})."""
    return SemiActiveLaw(doc["law"], doc["gains"], doc.get("env_kwargs"),
                         doc.get("env_id", SEMI_ACTIVE_ID))


def load_law(path: str | Path) -> SemiActiveLaw:
    return law_from_config(json.loads(Path(path).read_text()))


@dataclass(frozen=True)
class LawSearchResult:
    law: str
    gains: dict
    objective: float
    evaluations: int
    seconds: float
    provenance: dict

    def as_config(self, env_kwargs: dict, env_id: str) -> dict:
        return {"name": self.law, "law": self.law, "gains": self.gains,
                "env_kwargs": env_kwargs, "env_id": env_id, "provenance": self.provenance}


def search_law(law: str, suite: str = "train", *, env_kwargs: dict | None = None,
               env_id: str = SEMI_ACTIVE_ID, maxiter: int = 20, popsize: int = 8,
               seed: int = 0, suite_path=None) -> LawSearchResult:
    """Tune a law's gains on ``suite``: differential evolution on the mean per-step reward
    (the passive search's objective without the mass term), the whole population flown at
    once through one vector env."""
    from nes_env.evaluation.rollouts import policy_rollouts

    if law not in LAWS:
        raise ParameterError("law", law, "one of " + ", ".join(LAWS))
    scenarios, version = load_suite(suite, suite_path)
    low, _ = _SWITCHED[law]
    held = next(k for k in LAWS[law] if k not in _SWITCHED[law])
    bounds = [LAWS[law][low][1], (0.0, 1.0), LAWS[law][held][1]]
    env_kwargs = dict(env_kwargs or {})
    count = [0]

    def objective(x: np.ndarray) -> np.ndarray:  # x (3, S): S candidates at once
        s = x.shape[1]
        gains = {k: np.repeat(v, len(scenarios)) for k, v in _gains_of(law, x).items()}
        policy = SemiActiveLaw(law, gains, env_kwargs, env_id)
        rollouts = policy_rollouts(policy, list(scenarios) * s, env_kwargs, env_id)
        count[0] += s
        per_step = np.array([r.total_reward / r.planned_steps for r in rollouts])
        return -per_step.reshape(s, len(scenarios)).mean(axis=1)

    # the initial population holds the passive NES the law starts from (both values of the
    # switched setting equal to it), so the result is never worse than it on the objective
    rng = np.random.default_rng(seed)
    lows, highs = np.array(bounds).T
    init = lows + rng.uniform(size=(popsize * len(bounds), len(bounds))) * (highs - lows)
    passive = _passive_point(law, EnvConfig.from_kwargs(**semi_active_kwargs(env_id,
                                                                             **env_kwargs)))
    init[0] = np.clip([passive[low], 0.0, passive[held]], lows, highs)
    t0 = time.perf_counter()
    result = differential_evolution(objective, bounds, maxiter=maxiter, init=init,
                                    seed=seed, polish=False, tol=1e-8, vectorized=True,
                                    updating="deferred")
    seconds = time.perf_counter() - t0
    gains = {k: float(v) for k, v in _gains_of(law, result.x).items()}
    provenance = {
        "suite": suite, "suite_version": version, "seed": seed, "objective": -float(result.fun),
        "objective_definition": "mean per-step reward on the suite",
        "method": "scipy.optimize.differential_evolution (the passive settings in the "
                  "initial population), the population flown at once through one vector env",
        "budget": {"maxiter": maxiter, "popsize": popsize, "evaluations": count[0]},
        "seconds": round(seconds, 1), "env_id": env_id, "env_kwargs": env_kwargs,
        "search_variables": f"{low} in {list(bounds[0])}, the fraction of the way from it "
                            f"to the top of its range for the high value in [0, 1], {held} "
                            f"in {list(bounds[2])}",
    }
    return LawSearchResult(law, gains, -float(result.fun), count[0], seconds, provenance)


def _passive_point(law: str, config: EnvConfig) -> dict[str, float]:
    """The gains at which a law holds the configuration's initial (passive) settings."""
    log_k, c = float(np.log10(config.nes_stiffness)), float(config.nes_damping)
    if law == "groundhook":
        return {"damping_low": c, "damping_high": c, "log_stiffness": log_k}
    return {"log_stiffness_low": log_k, "log_stiffness_high": log_k, "damping": c}
