"""Model-predictive control: which sampling optimiser, at what cost (run by hand).

``python benchmarks/bench_mpc.py`` flies the MPC (:mod:`baselines.mpc`) with each optimiser
setting below on the five scenarios of the test suite that the first MPC probe was judged
on (two below the bare wing's flutter speed, three above it, where the best passive NES
diverges), at equal prediction budgets (candidate sequences × rounds per control step), and
prints RMS θ over the final quarter, the return and the wall time. The reference measured in
the same run is the passive evaluation of the same scenarios (the batched kernel), so the
time column is a ratio any machine reproduces. ``--suite test`` flies all 24 scenarios of
the test suite with the default settings: the issue's budget is ≤ 10 minutes on 2 cores.
``--oracle`` times the clairvoyant per-episode optimum (:mod:`baselines.oracle`, default
settings) on each of the five scenarios alone, started from the held settings and the MPC's
commands on it, as ``scripts/device_limits.py`` starts it: the budget is ≤ 2 minutes for
one 10 s scenario on 2 cores. ``--prediction [--baseline-tree DIR]`` times the planner's
prediction alone (one ``sequence_returns`` call of the default MPC: 32 training rows × 128
candidates × 0.3 s) on one thread, in ns per RK4 step, against its floor measured in the
same run (the same rows' control intervals as bare RK4 calls of the same steps, one
``advance`` per candidate), against the same candidates flown one at a time by the kernel
before the pairs (b8870e7's ``_returns``, copied here) in the same process (interleaved
rounds: the gain of flying them two side by side, with the returns checked equal), and
against another checkout (alternating fresh
interpreters). ``--act [--baseline-tree DIR]`` times the default MPC's ``act`` for 32
training rows (best of 10 calls) on 1 and on 2 threads.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from alternating import alternating

from baselines import resolve_policy
from baselines.mpc import MPCController
from baselines.oracle import episode_optimum
from nes_env.evaluation.metrics import episode_metrics
from nes_env.evaluation.rollouts import passive_rollouts, policy_rollouts
from nes_env.evaluation.suites import load_suite

PROBE = ("test-05", "test-11", "test-19", "test-22", "test-23")
SETTINGS = {  # name: MPCController keywords; samples × iterations = 64 except where said
    "mppi 64×1": dict(method="mppi", samples=64),
    "cem 32×2": dict(method="cem", samples=32, iterations=2),
    "cem 16×4": dict(method="cem", samples=16, iterations=4),
    "mppi 64×1, 0.6 s": dict(method="mppi", samples=64, horizon=0.6),
    "mppi 128×1 (2×)": dict(method="mppi", samples=128),
}


def fly(mpc: MPCController, scenarios) -> tuple[list, float]:
    t0 = time.perf_counter()
    rollouts = policy_rollouts(mpc, scenarios, mpc.env_kwargs, mpc.env_id)
    return rollouts, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default=None, help="fly every scenario of this suite with "
                        "the default settings instead of the comparison")
    parser.add_argument("--only", default=None, help="comma-separated names of SETTINGS")
    parser.add_argument("--oracle", action="store_true", help="time the per-episode optimum "
                        "on each scenario alone instead")
    parser.add_argument("--prediction", action="store_true", help="time the planner's "
                        "prediction alone against its RK4 floor instead")
    parser.add_argument("--act", action="store_true", help="time the MPC's act for 32 rows "
                        "on 1 and 2 threads instead")
    parser.add_argument("--baseline-tree", default=None, help="with --prediction or --act: "
                        "another checkout to time against")
    args = parser.parse_args()
    if args.prediction:
        return prediction_times(args.baseline_tree)
    if args.act:
        return act_times(args.baseline_tree)
    scenarios, _ = load_suite(args.suite or "test")
    if not args.suite:
        scenarios = [s for s in scenarios if s.name in PROBE]
    nes = resolve_policy("optimized-passive").policy
    passive_rollouts(nes, scenarios)  # compile / load caches
    fly(MPCController(samples=16, horizon=0.05), scenarios[:1])
    t0 = time.perf_counter()
    passive = passive_rollouts(nes, scenarios)
    t_ref = time.perf_counter() - t0
    print(f"{len(scenarios)} scenarios; reference: the passive evaluation, "
          f"{t_ref * 1e3:.1f} ms")
    if args.oracle:
        return oracle_times(scenarios, t_ref)
    rows = [("optimized-passive", passive, t_ref)]
    chosen = {"default": {}} if args.suite else {
        k: v for k, v in SETTINGS.items() if not args.only or k in args.only.split(",")}
    for name, kw in chosen.items():
        rollouts, seconds = fly(MPCController(**kw), scenarios)
        rows.append((name, rollouts, seconds))
    names = [s.name for s in scenarios]
    print(f"{'setting':20s} {'time':>8s} {'× passive':>10s} {'mean return':>12s} "
          f"{'IQM RMS θ':>10s} " + " ".join(f"{n:>9s}" for n in names[:8]))
    for name, rollouts, seconds in rows:
        rms = np.array([episode_metrics(r).metrics["rms_theta"] for r in rollouts])
        ret = np.mean([r.total_reward for r in rollouts])
        q = np.sort(rms)[len(rms) // 4: len(rms) - len(rms) // 4]
        print(f"{name:20s} {seconds:7.1f}s {seconds / t_ref:10.0f} {ret:12.3f} "
              f"{q.mean():10.4f} " + " ".join(f"{x:9.4f}" for x in rms[:8]))


def oracle_times(scenarios, t_ref: float) -> None:
    """Each scenario alone: the MPC's flight (a start), then the optimum from it."""
    mpc = MPCController()
    episode_optimum(scenarios[:1], sweeps=0)  # compile / load caches
    print(f"{'scenario':10s} {'duration':>8s} {'optimum':>9s} {'× reference':>16s} "
          f"{'return MPC → optimum':>22s}")
    for sc in scenarios:
        (start,), _ = fly(mpc, [sc])
        t0 = time.perf_counter()
        (best,) = episode_optimum([sc], {"mpc": [start.actions]}, env_kwargs=mpc.env_kwargs)
        seconds = time.perf_counter() - t0
        print(f"{sc.name:10s} {sc.duration:7.0f}s {seconds:8.1f}s {seconds / t_ref:16.0f} "
              f"{start.total_reward:10.3f} → {best.total_reward:9.3f}")


_MPC_ROWS = """
import time
import numpy as np
import gymnasium as gym
import nes_env
from nes_env.threads import set_num_threads
from baselines.mpc import MPCController, mpc_placement
kw = mpc_placement()
venv = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=32,
                    vectorization_mode="vector_entry_point", **kw).unwrapped
obs, _ = venv.reset(seed=0)
mpc = MPCController(env_kwargs=kw, seed=0)
"""  # the default MPC and 32 training rows: what --prediction and --act time
# the default MPC's prediction from 32 training rows [ns per RK4 step, 1 thread], and (with
# FLOOR) the floor: each candidate's 30 control intervals as bare RK4 calls from its row
PREDICTION = _MPC_ROWS + """
from nes_env.tasks.planning import sequence_returns
for _ in range(20):  # into the flight, the device moving
    obs, *_ = venv.step(mpc.act(obs, venv.task_batch))
batch = venv.task_batch
set_num_threads(1)
K, H = mpc.samples, mpc.horizon_steps
sub = venv.config.substeps
candidates = np.random.default_rng(0).uniform(-1.0, 1.0, (batch.n, K, H, mpc.k))
steps = batch.n * K * H * sub
def best(fn):
    fn()
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times) * 1e9 / steps
# a checkout before the prediction dropped its unused observation size takes it too
import inspect
from nes_env.tasks.observation import observation_layout
extra = ([len(observation_layout(venv.config))]
         if "n_obs" in inspect.signature(sequence_returns).parameters else [])
t_pred = best(lambda: sequence_returns(batch.WS, batch.steps, batch.const, candidates,
                                       *extra))
if FLOOR:
    from nes_env.integrate import advance
    from nes_env.tasks.step import WORKSPACE
    rows = [(batch.WS[i, WORKSPACE.slice("state")].copy(),
             batch.WS[i, WORKSPACE.slice("params")].copy()) for i in range(batch.n)]
    dt = venv.config.dt
    def floor():
        for y, p in rows:
            for _ in range(K):
                advance(y.copy(), p, dt, H * sub)
    # the candidates one at a time: the planner's kernel before its pairs (b8870e7's
    # _returns, calm air), in this process, timed in rounds interleaved with the pairs:
    # the pairs' gain, robust to a host whose load drifts
    from numba import njit, prange
    from nes_env.tasks.step import step_reward
    @njit(error_model="numpy", parallel=True)
    def _returns_alone(WS, steps, const, actions, out):
        n, K, H = actions.shape[0], actions.shape[1], actions.shape[2]
        for idx in prange(n * K):
            i, k = idx // K, idx % K
            ws = WS[i].copy()
            gust = WS[i, :0]
            total = 0.0
            for t in range(H):
                r, st = step_reward(ws, actions[i, k, t], steps[i] + t + 1, const, gust)
                total += r
                if st != 0:
                    break
            out[i, k] = total
    def one_at_a_time(WS, steps, const, actions, out):
        threads_for(WS.shape[0] * actions.shape[1], actions.shape[2] * sub)
        _returns_alone(WS, steps, const, actions, out)
    from nes_env.threads import threads_for
    alone = np.zeros((batch.n, K))
    one_at_a_time(batch.WS, batch.steps, batch.const, candidates, alone)
    paired = sequence_returns(batch.WS, batch.steps, batch.const, candidates)[0]
    assert np.array_equal(alone, paired), "the pairs' returns differ from one at a time"
    pairs, alones = [], []
    for _ in range(7):
        pairs.append(best(lambda: sequence_returns(batch.WS, batch.steps, batch.const,
                                                   candidates)))
        alones.append(best(lambda: one_at_a_time(batch.WS, batch.steps, batch.const,
                                                 candidates, alone)))
    gain = float(np.median(np.array(alones) / np.array(pairs)))
    print(min(t_pred, *pairs), best(floor), min(alones), gain)
print(t_pred)
"""


def prediction_times(baseline_tree: str | None) -> None:
    """The prediction [ns per RK4 step, 1 thread] against its floor and another checkout."""
    import os
    import subprocess
    import sys

    code = "FLOOR = True\n" + PREDICTION
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=os.getcwd()).stdout.split()
    t_pred, t_floor, t_alone, gain = (float(v) for v in out[:4])
    print(f"prediction (32 rows x 128 candidates x 0.3 s, 1 thread): {t_pred:6.1f} ns per "
          f"RK4 step; its RK4 floor {t_floor:6.1f} ns: {t_pred / t_floor:.2f} x")
    print(f"  candidates side by side against one at a time (step_reward), interleaved "
          f"rounds: {gain:.2f} x (one at a time {t_alone:6.1f} ns; the same returns)")
    if baseline_tree:
        here, there = alternating(baseline_tree, "FLOOR = False\n" + PREDICTION, rounds=3)
        print(f"prediction: {here:6.1f} ns per RK4 step here, {there:6.1f} in {baseline_tree} "
              f"(median of alternating rounds): {there / here:.2f} x faster here")


# the default MPC's act for 32 training rows, 5 steps into their flights [ms, best of 10]
ACT = _MPC_ROWS + """
set_num_threads({threads})
for _ in range(5):
    obs, *_ = venv.step(mpc.act(obs, venv.task_batch))
times = []
for _ in range(10):
    t0 = time.perf_counter()
    action = mpc.act(obs, venv.task_batch)
    times.append(time.perf_counter() - t0)
    obs, *_ = venv.step(action)
print(1e3 * min(times))
"""


def act_times(baseline_tree: str | None) -> None:
    """The MPC's act for 32 rows [ms] on 1 and 2 threads, here and (alternating fresh
    interpreters) in another checkout."""
    from alternating import alternating, run_snippet

    for threads in (1, 2):
        snippet = ACT.format(threads=threads)
        if baseline_tree:
            here, there = alternating(baseline_tree, snippet, rounds=3)
            print(f"act, 32 rows, {threads} thread(s): {here:6.1f} ms here, {there:6.1f} ms in "
                  f"{baseline_tree} (median of alternating rounds): {there / here:.2f} x "
                  f"faster here")
        else:
            print(f"act, 32 rows, {threads} thread(s): {run_snippet('.', snippet):6.1f} ms")


if __name__ == "__main__":
    main()
