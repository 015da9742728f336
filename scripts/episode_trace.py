"""One scenario flown by several policies, traced: how each spends its device.

Where a learned student misses the bar (``scripts/near_mpc.py``) the RMS pitch says by how
much, not why. This flies one scenario of a suite with each policy and writes, per policy,
the RMS θ (the evaluation's, over the episode's last quarter) and that of every
second, and the trace at a few instants: θ [rad], the NES deflection
y2 [m], the self-powered store [J/m], the device's stiffness k_n2 [N/m³] and damping
C_y2 [N s/m] and its command (stiffness, damping; each in [-1, 1]). A self-powered device
may stiffen only with energy it stored by softening while deflected (docs/device.md):
the store and the stiffness show whether a policy harvests.

    python scripts/episode_trace.py --scenario test-16 --out results/episode-trace-test-16.json \
        --policies runs/ppo-semi-active-mpc-distilled-wide-rk5-seeds0-2/seed1 \
        --mpc-objective pitch_weight=30,prediction_substeps=5

``--policies``: what ``nes-env evaluate --policy`` takes (a baseline, ``mpc``, a run
folder); ``--mpc-objective``: an aimed MPC (``scripts/near_mpc.py``'s), flown first.
``--at``: the instants traced [s], comma-separated.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import nes_env  # noqa: F401  (first: the matrix kernels of an AVX2 machine)

# isort: split
import numpy as np
from near_mpc import aimed_mpc, parse_objective
from results_file import begin_results, end_results

from baselines import resolve_policy
from nes_env.cli.parsing import run_reporting
from nes_env.evaluation.evaluate import fly
from nes_env.evaluation.metrics import episode_metrics
from nes_env.evaluation.suites import load_suite
from nes_env.files import check_output
from nes_env.params import ParameterError

AT = "0,0.1,0.2,0.3,0.4,0.5,0.6,0.8,1,2,5"  # [s]: the transient, then the settled motion
MAX_POLICIES = 16  # each flies one episode: a bounded cost


def instants(text: str, duration: float) -> list[float]:
    """``--at``: distinct instants in [0, the scenario's duration] [s], in order."""
    try:
        times = sorted({float(t) for t in text.split(",")})
    except ValueError:
        times = []
    if not times or times[0] < 0.0 or times[-1] > duration or not 1 <= len(times) <= 100:
        raise ParameterError("at", text, f"1 to 100 comma-separated instants in [0, "
                             f"{duration:g}] s")
    return times


def trace(rollout, times: list[float]) -> dict:
    """A rollout's RMS θ (the evaluation's: its last quarter), that of each whole second,
    and its state, store, device and command at ``times`` (the last command held past the
    episode's end)."""
    dt = rollout.control_dt
    theta = rollout.states[:, 1]
    per = round(1.0 / dt)
    seconds = [float(np.sqrt(np.mean(theta[i:i + per] ** 2)))
               for i in range(0, len(theta) - 1, per)]
    rows = []
    for t in times:
        i = min(round(t / dt), len(theta) - 1)
        k, c = rollout.settings[i]
        command = None if rollout.actions is None else \
            rollout.actions[min(i, len(rollout.actions) - 1)].tolist()
        rows.append({"t": i * dt, "theta": float(theta[i]), "y2": float(rollout.states[i, 2]),
                     "store": float(rollout.info("energy_store")[i]), "k_n2": float(k),
                     "c_y2": float(c), "command": command})
    return {"rms_theta": episode_metrics(rollout).metrics["rms_theta"],
            "rms_theta_per_second": seconds,
            "steps": len(theta) - 1, "trace": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", required=True, help="a scenario of --suite, e.g. test-16")
    p.add_argument("--suite", default="test")
    p.add_argument("--policies", nargs="*", default=[], help="what nes-env evaluate takes")
    p.add_argument("--mpc-objective", default=None,
                   help="an aimed MPC flown first (scripts/near_mpc.py's --mpc-objective)")
    p.add_argument("--at", default=AT, help=f"instants traced [s] (default {AT})")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args(argv)
    head, t0, metadata = begin_results("episode_trace.py", args.out, argv)
    check_output(args.out, overwrite=args.overwrite, name="out", suffix=".json")
    scenarios, _ = load_suite(args.suite)
    named = {s.name: s for s in scenarios}
    if args.scenario not in named:
        raise ParameterError("scenario", args.scenario, f"a scenario of {args.suite} "
                             f"({scenarios[0].name} … {scenarios[-1].name})")
    scenario = named[args.scenario]
    times = instants(args.at, scenario.duration)
    if not 1 <= len(args.policies) + (args.mpc_objective is not None) <= MAX_POLICIES:
        raise ParameterError("policies", " ".join(args.policies),
                             f"1 to {MAX_POLICIES} policies with --mpc-objective")
    flown = [] if args.mpc_objective is None else [
        (f"mpc {args.mpc_objective}", aimed_mpc(parse_objective(args.mpc_objective)))]
    flown += [(str(spec), resolve_policy(spec)) for spec in args.policies]  # all, first
    out = {**head, "suite": args.suite, "scenario": scenario.name,
           "speed": scenario.speed, "policies": {}}
    for label, policy in flown:
        (rollout,) = fly(policy, [scenario])
        out["policies"][label] = found = trace(rollout, times)
        print(f"{label}: RMS θ {found['rms_theta']:.4f} rad (last quarter); per second "
              + " ".join(f"{x:.4f}" for x in found["rms_theta_per_second"]))
        for row in found["trace"]:
            command = "" if row["command"] is None else \
                " command " + " ".join(f"{x:+.2f}" for x in row["command"])
            print(f"  t {row['t']:5.2f} s  θ {row['theta']:+.4f}  y2 {row['y2']:+.4f}  "
                  f"store {row['store']:.2e}  k_n2 {row['k_n2']:.3g}  "
                  f"C_y2 {row['c_y2']:.3g}{command}")
    end_results(out, args.out, t0, metadata, args.overwrite)
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("episode_trace.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
