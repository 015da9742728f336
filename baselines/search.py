"""Global search for the best passive NES on a scenario suite (scipy differential evolution).

Objective (maximised): the design-env reward averaged over the suite — each scenario's
return divided by its number of control steps, minus ``mass_penalty · m2/m1`` (a constant
when the mass ratio is fixed). Variables: location d [semichords, the whole chord], log10 k_n2
[N/m³] and C_y2 [N s/m] at a fixed mass ratio (default 5 %), optionally the mass ratio.
The paper's configurations seed the initial population, so the result is never worse than
them on the objective. Candidates are evaluated through :func:`passive_rollouts` (the
batched kernel); ``executor`` (a ``concurrent.futures.Executor``, e.g. a process pool with
the spawn start method — numba's OpenMP threads make fork unsafe — or
``distributed.Client(address).get_executor()``) spreads the population across workers.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from nes_env.evaluation.rollouts import passive_rollouts
from nes_env.evaluation.suites import Scenario, load_suite
from nes_env.params import NESParams, wing_preset

from .configs import PASSIVE_CONFIGS

__all__ = ["SearchResult", "SuiteObjective", "oracle_schedule", "scenario_optimum",
           "search_passive"]

# The design ranges of the per-scenario search: log10 k_n2 [N/m³] and C_y2 [N s/m] (the
# task's default stiffness_range and damping_range).
SCHEDULE_BOUNDS = ((3.0, 6.0), (0.01, 2.0))


@dataclass(frozen=True)
class SuiteObjective:
    """Picklable objective: x → −(mean per-step reward − mass penalty) on the scenarios."""

    scenarios: tuple[Scenario, ...]
    mass_ratio: float | None
    mass_penalty: float
    env_kwargs: tuple = ()

    def nes(self, x: np.ndarray) -> NESParams:
        mu = float(x[3]) if self.mass_ratio is None else self.mass_ratio
        return NESParams(mass_ratio=mu, location=float(x[0]), k_n2=float(10.0 ** x[1]),
                         C_y2=float(x[2]))

    def score(self, nes: NESParams) -> float:
        """The (maximised) objective of a NES."""
        rollouts = passive_rollouts(nes, self.scenarios, dict(self.env_kwargs))
        per_step = np.mean([r.total_reward / r.planned_steps for r in rollouts])
        return float(per_step - self.mass_penalty * nes.mass_ratio)

    def __call__(self, x: np.ndarray) -> float:
        return -self.score(self.nes(x))


@dataclass(frozen=True)
class SearchResult:
    nes: NESParams
    objective: float
    evaluations: int
    seconds: float
    provenance: dict


def search_passive(suite: str = "train", *, mass_ratio: float | None = 0.05,
                   mass_penalty: float = 2.0, maxiter: int = 30, popsize: int = 12,
                   seed: int = 0, suite_path=None, executor: Executor | None = None,
                   env_kwargs: dict | None = None) -> SearchResult:
    """Differential evolution over (d, log10 k_n2, C_y2[, m2/m1]) on ``suite``."""
    scenarios, version = load_suite(suite, suite_path)
    wing = wing_preset(scenarios[0].wing)
    lo_d, hi_d = wing.nes_location_range
    bounds = [(lo_d, hi_d), (3.0, 6.0), (0.01, 2.0)]
    if mass_ratio is None:
        bounds.append((0.0, 0.1))
    objective = SuiteObjective(tuple(scenarios), mass_ratio, mass_penalty,
                               tuple(sorted((env_kwargs or {}).items())))
    rng = np.random.default_rng(seed)
    n_pop = popsize * len(bounds)
    lows, highs = np.array(bounds).T
    init = lows + rng.uniform(size=(n_pop, len(bounds))) * (highs - lows)
    paper = [c for n, c in PASSIVE_CONFIGS.items() if n.startswith("paper-")
             and (mass_ratio is None or c.mass_ratio == mass_ratio)]
    for k, c in enumerate(paper[:n_pop]):
        row = [c.location, np.log10(c.k_n2), c.C_y2]
        init[k] = row if mass_ratio is not None else [*row, c.mass_ratio]
    t0 = time.perf_counter()
    result = differential_evolution(
        objective, bounds, maxiter=maxiter, init=init, seed=seed, polish=False, tol=1e-8,
        updating="deferred" if executor is not None else "immediate",
        workers=executor.map if executor is not None else 1)
    seconds = time.perf_counter() - t0
    best = objective.nes(result.x)
    provenance = {
        "suite": suite, "suite_version": version, "seed": seed, "objective": -float(result.fun),
        "objective_definition": "mean per-step reward on the suite minus mass_penalty * m2/m1",
        "mass_penalty": mass_penalty,
        "mass_ratio": "searched" if mass_ratio is None else mass_ratio,
        "method": "scipy.optimize.differential_evolution (paper configs in the initial population)",
        "budget": {"maxiter": maxiter, "popsize": popsize, "evaluations": int(result.nfev)},
        "seconds": round(seconds, 1), "env_kwargs": dict(env_kwargs or {}),
    }
    return SearchResult(best, -float(result.fun), int(result.nfev), seconds, provenance)


def scenario_optimum(scenario: Scenario, placement: NESParams, *,
                     starts: Sequence[NESParams] = (), maxiter: int = 25, popsize: int = 10,
                     seed: int = 0) -> tuple[NESParams, float]:
    """The (k_n2, C_y2) at ``placement``'s mass and location with the best return on one
    scenario, and that return: an **oracle** (it knows the scenario's gust and turbulence),
    the upper bound of any schedule at this placement. Differential evolution, the whole
    population flown in one batch; ``placement`` itself and ``starts`` (e.g. what a learned
    schedule chose) seed the population, so the optimum is never worse than any of them."""
    def designs(x: np.ndarray) -> list[NESParams]:
        return [NESParams(mass_ratio=placement.mass_ratio, location=placement.location,
                          k_n2=float(10.0 ** k), C_y2=float(c)) for k, c in x.T]

    def cost(x: np.ndarray) -> np.ndarray:  # x: (2, S), the population
        rollouts = passive_rollouts(designs(x), [scenario] * x.shape[1])
        return -np.array([r.total_reward for r in rollouts])

    lows, highs = np.array(SCHEDULE_BOUNDS).T
    rng = np.random.default_rng(seed)
    init = lows + rng.uniform(size=(popsize * 2, 2)) * (highs - lows)
    for k, nes in enumerate([placement, *starts][:len(init)]):
        init[k] = np.clip([np.log10(nes.k_n2), nes.C_y2], lows, highs)
    result = differential_evolution(cost, SCHEDULE_BOUNDS, maxiter=maxiter, init=init,
                                    seed=seed, polish=False, tol=1e-8, vectorized=True,
                                    updating="deferred")
    return designs(np.asarray(result.x)[:, None])[0], -float(result.fun)


def oracle_schedule(scenarios: Sequence[Scenario], placement: NESParams, *,
                    starts: Sequence[Sequence[NESParams]] | None = None, **search
                    ) -> list[NESParams]:
    """:func:`scenario_optimum` of every scenario (``starts[i]``: scenario i's extra
    starting designs)."""
    starts = starts or [()] * len(scenarios)
    return [scenario_optimum(sc, placement, starts=st, **search)[0]
            for sc, st in zip(scenarios, starts, strict=True)]
