"""What a learned design (or scheduled NES) chooses against the flight condition, beside the
best settings of each test scenario found one by one (the oracle schedule).

Run: ``python scripts/design_schedule.py --run RUN_DIR --out docs/figures/scheduled_nes.png``
(RUN_DIR: a ``train.py --env design`` run, e.g. ``--variant scheduled``). Prints, and plots
against the gust peak U_ds for several speeds, the cubic stiffness and damping the policy
picks, the per-scenario optimum of the test suite at the same placement (differential
evolution per scenario, ~40 s; ``--no-oracle`` skips it) and the single best passive design.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import nes_env  # noqa: F401  (first: the matrix kernels of an AVX2 machine)

# isort: split
import numpy as np

from baselines import resolve_policy
from baselines.configs import passive_config
from nes_env.cli.parsing import run_reporting
from nes_env.envs import design_kwargs
from nes_env.envs.design import AirfoilNESDesignEnv
from nes_env.evaluation.rollouts import passive_rollouts
from nes_env.evaluation.suites import load_suite
from nes_env.files import check_output, write_text
from nes_env.params import NESParams
from nes_env.plotting import save_figure, subplots


def chosen(policy, env, speed, amplitude, length=1.75) -> NESParams:
    obs, _ = env.reset(seed=0, options={"speed": speed, "gust_amplitude": amplitude,
                                        "gust_length": length})
    return env.design_from_action(np.asarray(policy(obs[None]))[0])


def oracle(placement: NESParams, suite: str = "test") -> list[dict]:
    """The best (k_n2, C_y2) of each scenario at the placement, one scenario at a time."""
    from scipy.optimize import differential_evolution

    scenarios, _ = load_suite(suite)
    rng = np.random.default_rng(0)
    out = []
    for sc in scenarios:
        def cost(x, sc=sc):
            nes = NESParams(mass_ratio=placement.mass_ratio, location=placement.location,
                            k_n2=10 ** x[0], C_y2=x[1])
            return -passive_rollouts(nes, [sc])[0].total_reward

        start = [np.log10(placement.k_n2), placement.C_y2]
        init = np.vstack([start, rng.uniform([3, 0.01], [6, 2], (19, 2))])
        r = differential_evolution(cost, [(3, 6), (0.01, 2)], maxiter=25, init=init, seed=0,
                                   polish=False, tol=1e-8)
        out.append({"scenario": sc.name, "speed": sc.speed, "gust_amplitude": sc.gust_amplitude,
                    "return_passive": -cost(start), "return_best": -float(r.fun),
                    "log10_k_n2": float(r.x[0]), "C_y2": float(r.x[1])})
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", required=True, help="a train.py --env design run folder")
    p.add_argument("--out", required=True, help="the figure (PNG)")
    p.add_argument("--json", default=None, help="also write the numbers as JSON")
    p.add_argument("--no-oracle", action="store_true", help="skip the per-scenario optimum")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    out = check_output(args.out, overwrite=args.overwrite, name="out", suffix=".png")
    resolved = resolve_policy(args.run)
    if resolved.kind != "design":
        print(f"--run: {args.run} is not a design run", file=sys.stderr)
        return 2
    env = AirfoilNESDesignEnv(**design_kwargs(resolved.env_id, **resolved.env_kwargs))
    best = passive_config("optimized-passive")
    amps = np.linspace(0.5, 4.5, 17)
    speeds = (17.2, 18.0, 18.8, 19.4)
    table = {s: [chosen(resolved.policy, env, s, a) for a in amps] for s in speeds}
    points = [] if args.no_oracle else oracle(env.space.reference)

    fig, (ax_k, ax_c) = subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for s, designs in table.items():
        ax_k.plot(amps, [d.k_n2 for d in designs], "-", label=f"policy, U = {s} m/s")
        ax_c.plot(amps, [d.C_y2 for d in designs], "-")
    if points:
        ax_k.scatter([q["gust_amplitude"] for q in points], [10 ** q["log10_k_n2"]
                                                             for q in points],
                     c=[q["speed"] for q in points], cmap="viridis", marker="o",
                     label="best per test scenario (colour: U)")
        ax_c.scatter([q["gust_amplitude"] for q in points], [q["C_y2"] for q in points],
                     c=[q["speed"] for q in points], cmap="viridis", marker="o")
    ax_k.axhline(best.k_n2, color="k", ls="--", label="optimized-passive (one design)")
    ax_c.axhline(best.C_y2, color="k", ls="--")
    ax_k.set_yscale("log")
    ax_k.set_xlabel("gust peak U_ds [m/s]")
    ax_c.set_xlabel("gust peak U_ds [m/s]")
    ax_k.set_ylabel("k_n2 [N/m³]")
    ax_c.set_ylabel("C_y2 [N s/m]")
    ax_k.legend(fontsize=7)
    fig.suptitle(f"{resolved.name}: settings chosen against the flight condition")
    save_figure(fig, out, overwrite=args.overwrite)
    print(f"{'U [m/s]':>8s} {'U_ds [m/s]':>10s} {'k_n2 [N/m^3]':>13s} {'C_y2 [N s/m]':>13s}")
    for s, designs in table.items():
        for a, d in list(zip(amps, designs, strict=True))[::4]:
            print(f"{s:8.2f} {a:10.2f} {d.k_n2:13.4g} {d.C_y2:13.3f}")
    if points:
        print(f"oracle (best per test scenario): mean return "
              f"{np.mean([q['return_best'] for q in points]):.2f} against "
              f"{np.mean([q['return_passive'] for q in points]):.2f} for the single design")
    if args.json:
        write_text(args.json, json.dumps({"policy": {str(s): [[float(a), d.k_n2, d.C_y2]
                                                             for a, d in zip(amps, ds,
                                                                             strict=True)]
                                                     for s, ds in table.items()},
                                          "oracle": points}, indent=1) + "\n",
                   overwrite=args.overwrite)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("design_schedule.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
