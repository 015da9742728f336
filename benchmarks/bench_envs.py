"""Environment throughput on a quiet and on a busy machine, against references measured in
the same run.

Run by hand: ``python benchmarks/bench_envs.py [--quick] [--baseline-tree DIR]``. Prints

- steps/s of ``gym.make`` single envs (v1: self-powered device with its first-order
  response; v0: the instantaneous ideal device) against ``CartPole-v1``, and the ratios
  the single env is judged by (v1 and v0 / CartPole, out of the lab / the state
  observation) timed in turn within each of seven rounds on the quiet machine (median and
  range: a host whose speed drifts moves both envs of a round alike);
- env-steps/s of the native vector env at 8, 32, 64 and 1024 envs, at 1024 against its
  compiled batch step alone (what the Python around the kernel costs), and at 32 through
  SB3's VecEnv interface (``SB3VecEnv``: what PPO collects its rollouts from); the batch
  step's rows flown two side by side (``step_one_pair``) against one at a time (the
  kernel before the pairs, b8870e7's ``env_step_batch``, copied here), on one thread, in
  interleaved rounds, the states checked equal;
- the same out of the lab (accelerometers, sensor noise, a two-step delay), single and
  1024 envs, against the state observation;
- the cost of a reset in calm air, in Dryden and in von Kármán turbulence;

each measured twice: on a quiet machine, and with one busy-looping process per core
competing for the cores (as when a user runs several jobs at once). ``--baseline-tree DIR``
also times the single env of another checkout (e.g. ``git worktree add DIR <commit>``) in
alternating rounds, and prints the ratio of the medians (how much a change costs the hot
path). Actions are pre-sampled so only ``step`` is timed.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np
from alternating import alternating

import nes_env  # noqa: F401
from nes_env import get_num_threads

V1, V0 = "nes_env/AirfoilNES-v1", "nes_env/AirfoilNES-v0"


def _single_env(env_id: str, n_steps: int, **kwargs):
    """A timer of ``gym.make(env_id)``'s ``step``: a function of no argument that flies the
    next ``n_steps`` pre-sampled actions (resetting where an episode ends) and returns its
    steps/s; warmed up (compilation, the passive checker)."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(n_steps)]
    for a in actions[:100]:
        if any(env.step(a)[2:4]):
            env.reset()

    def rate() -> float:
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return n_steps / (time.perf_counter() - t0)

    return rate


def single_env_rate(env_id: str, n_steps: int, **kwargs) -> float:
    return _single_env(env_id, n_steps, **kwargs)()


class MinimalEnv(gym.Env):
    """The least a Gymnasium env around v1's compiled step can be: ``step`` calls the same
    kernel (:func:`~nes_env.tasks.step.env_step`) on v1's workspace from its reset, with a
    fresh observation and an empty info, no checks: the floor of the single env's own
    Python (issue #25 quotes such an env at 2.4x CartPole)."""

    def __init__(self):
        self._v1 = gym.make(V1).unwrapped
        self.observation_space = self._v1.observation_space
        self.action_space = self._v1.action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, _ = self._v1.reset(seed=seed, options=options)
        self._ws, self._const, self._gust = self._v1._ws, self._v1._const, self._v1._no_gust
        self._shape, self._steps = obs.shape, 0
        return obs, {}

    def step(self, action):
        from nes_env.tasks.step import env_step

        obs = np.empty(self._shape, np.float32)
        self._steps += 1
        reward, status = env_step(self._ws, action, self._steps, self._const, self._gust, obs)
        return obs, float(reward), status != 0, False, {}


MINIMAL = "bench/MinimalNES-v0"
if MINIMAL not in gym.registry:  # the same wrappers as v1's gym.make
    gym.register(MINIMAL, entry_point=MinimalEnv,
                 max_episode_steps=gym.spec(V1).max_episode_steps)


def interleaved_ratios(n_steps: int, rounds: int = 7) -> dict[str, tuple[float, float, float]]:
    """The single env's goals of issue #25, each a ratio of two envs timed in turn within
    each of ``rounds`` rounds (``n_steps`` steps each): (median, lowest, highest) over the
    rounds of v1 / CartPole, v0 / CartPole, v1 out of the lab / v1 with the state
    observation, and v1 / :class:`MinimalEnv` (what the env's own Python costs) and that
    env / CartPole. A host whose speed drifts between two separate timings moves both
    envs of a round alike."""
    envs = {"CartPole": _single_env("CartPole-v1", n_steps), "v1": _single_env(V1, n_steps),
            "v0": _single_env(V0, n_steps),
            "out of lab": _single_env(V1, n_steps, **OUT_OF_LAB),
            "minimal": _single_env(MINIMAL, n_steps)}
    pairs = {"single v1 / CartPole": ("v1", "CartPole"),
             "single v0 / CartPole": ("v0", "CartPole"),
             "single out of the lab / state observation": ("out of lab", "v1"),
             "single v1 / the minimal env around its step": ("v1", "minimal"),
             "the minimal env / CartPole": ("minimal", "CartPole")}
    ratios: dict[str, list[float]] = {key: [] for key in pairs}
    for _ in range(rounds):
        rates = {name: timer() for name, timer in envs.items()}
        for key, (a, b) in pairs.items():
            ratios[key].append(rates[a] / rates[b])
    return {key: (float(np.median(r)), min(r), max(r)) for key, r in ratios.items()}


# A controller out of the lab: accelerometers, sensor noise, a delay of two control steps.
OUT_OF_LAB = {"observation": "sensors", "sensor_noise": 0.01, "observation_delay": 2}


def _batch_rate(step, actions: np.ndarray, num_envs: int, n_steps: int) -> float:
    """env-steps/s of ``step`` (one batch step of ``num_envs`` rows) over ``n_steps`` calls
    cycling through ``actions``, after five warm-up calls."""
    for k in range(5):
        step(actions[k % len(actions)])
    t0 = time.perf_counter()
    for k in range(n_steps):
        step(actions[k % len(actions)])
    return num_envs * n_steps / (time.perf_counter() - t0)


def _actions(shape: tuple, dtype=np.float32) -> np.ndarray:
    return np.random.default_rng(0).uniform(-1, 1, size=(8, *shape)).astype(dtype)


def vector_env_rate(num_envs: int, n_steps: int, **kwargs) -> float:
    venv = gym.make_vec(V1, num_envs=num_envs, **kwargs)
    venv.reset(seed=0)
    return _batch_rate(venv.step, _actions(venv.action_space.shape), num_envs, n_steps)


def sb3_adapter_rate(num_envs: int, n_steps: int) -> float:
    """env-steps/s of the vector env seen through SB3's VecEnv interface (SB3VecEnv: dones,
    one info dict per sub-env), what PPO collects its rollouts from."""
    from nes_env.sb3.vec_env import SB3VecEnv

    venv = SB3VecEnv(gym.make_vec(V1, num_envs=num_envs))
    venv.seed(0)
    venv.reset()
    return _batch_rate(venv.step, _actions((num_envs, *venv.action_space.shape)), num_envs,
                       n_steps)


def batch_kernel_rate(num_envs: int, n_steps: int) -> float:
    """env-steps/s of the vector env's compiled step alone (TaskBatch.step: the same rows,
    no Python around them): the reference the vector env is measured against."""
    venv = gym.make_vec(V1, num_envs=num_envs, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    batch = venv.unwrapped.task_batch
    stepping = np.ones(num_envs, dtype=bool)
    return _batch_rate(lambda a: batch.step(a, stepping),
                       _actions(venv.action_space.shape, np.float64), num_envs, n_steps)


def pair_gain(num_envs: int, n_steps: int) -> tuple[float, float]:
    """(the step kernel's rows flown two side by side against one at a time, b8870e7's
    kernel copied here, median of 7 interleaved rounds on one thread; env-steps/s side by
    side): both from the same workspaces, their states checked equal after."""
    from numba import njit, prange

    from nes_env.tasks.step import env_step_batch, step_one, valid_action
    from nes_env.threads import set_num_threads, threads_for

    @njit(error_model="numpy", parallel=True)
    def one_at_a_time(WS, actions, steps, const, gusts, obs, rewards, status):
        # the batch kernel before its pairs (b8870e7's env_step_batch, every row stepping)
        for i in range(WS.shape[0]):
            if not valid_action(actions[i]):
                return False
        for i in prange(WS.shape[0]):
            steps[i] += 1
            rewards[i], status[i] = step_one(WS[i], actions[i], steps[i], const, gusts[i],
                                             obs[i])
        return True

    venv = gym.make_vec(V1, num_envs=num_envs, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    batch = venv.unwrapped.task_batch
    stepping = np.ones(num_envs, dtype=bool)
    actions = np.random.default_rng(0).uniform(-1, 1, (num_envs, *venv.action_space.shape[1:]))
    start = (batch.WS.copy(), batch.steps.copy())
    threads = get_num_threads()
    set_num_threads(1)
    threads_for(num_envs, 1)  # numba's count for the kernel called directly below

    def paired():
        batch.WS[:], batch.steps[:] = start
        for _ in range(n_steps):
            env_step_batch(batch.WS, actions, batch.steps, batch.const, batch.gusts,
                           batch.obs, batch.rewards, batch.status, stepping)

    def alone():
        batch.WS[:], batch.steps[:] = start
        for _ in range(n_steps):
            one_at_a_time(batch.WS, actions, batch.steps, batch.const, batch.gusts,
                          batch.obs, batch.rewards, batch.status)

    alone()
    after_alone = batch.WS.copy()
    paired()
    if not np.array_equal(batch.WS, after_alone):
        raise AssertionError("rows side by side differ from one at a time")
    ratios, rates = [], []
    for _ in range(7):
        t0 = time.perf_counter()
        paired()
        t1 = time.perf_counter()
        alone()
        t2 = time.perf_counter()
        ratios.append((t2 - t1) / (t1 - t0))
        rates.append(num_envs * n_steps / (t1 - t0))
    set_num_threads(threads)
    return float(np.median(ratios)), float(np.median(rates))


def reset_cost(n: int, **kwargs) -> float:
    """Seconds per reset (the reset gust flown, the turbulence filter discretised)."""
    env = gym.make(V1, **kwargs)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(n):
        env.reset()
    return (time.perf_counter() - t0) / n


@contextlib.contextmanager
def busy_machine():
    """One busy-looping process per core for the duration of the block."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
             for _ in range(os.cpu_count() or 1)]
    time.sleep(0.5)
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


def measure(quick: bool) -> dict[str, float]:
    n = 5_000 if quick else 30_000
    out = {"CartPole-v1": single_env_rate("CartPole-v1", n),
           f"{V1} (single)": single_env_rate(V1, n),
           f"{V0} (single)": single_env_rate(V0, n),
           f"{V1} out of lab (single)": single_env_rate(V1, n, **OUT_OF_LAB)}
    for num_envs in (8, 32, 64, 1024):
        steps = max(20, (20_000 if quick else 200_000) // num_envs)
        out[f"vector env, {num_envs} envs"] = vector_env_rate(num_envs, steps)
        if num_envs == 32:  # PPO's default count
            out["SB3 adapter, 32 envs"] = sb3_adapter_rate(num_envs, steps)
    out["vector env, 1024 out of lab"] = vector_env_rate(1024, steps, **OUT_OF_LAB)
    out["step kernel alone, 1024 rows"] = batch_kernel_rate(1024, steps)
    out["step kernel, pairs / one at a time (1 thread)"], _ = pair_gain(1024, 10)
    k = 50 if quick else 300
    out["reset, calm [us]"] = 1e6 * reset_cost(k)
    out["reset, Dryden [us]"] = 1e6 * reset_cost(k, turbulence="dryden")
    out["reset, von Karman [us]"] = 1e6 * reset_cost(k, turbulence="von_karman")
    return out


_SINGLE_ENV = """
import time
import gymnasium as gym, nes_env
env = gym.make({env_id!r}, **{kwargs!r}); env.reset(seed=0); env.action_space.seed(0)
acts = [env.action_space.sample() for _ in range({n})]
for a in acts[:200]:
    if any(env.step(a)[2:4]): env.reset()
t0 = time.perf_counter()
for a in acts:
    _, _, te, tr, _ = env.step(a)
    if te or tr: env.reset()
print({n} / (time.perf_counter() - t0))
"""

# a small vector env (what SB3 trains with): the Python around each batch step shows here
_VECTOR_ENV = """
import time
import gymnasium as gym, numpy as np, nes_env
venv = gym.make_vec({env_id!r}, num_envs={num_envs}); venv.reset(seed=0)
acts = np.random.default_rng(0).uniform(-1, 1, (8, *venv.action_space.shape)).astype("f4")
for k in range(200): venv.step(acts[k % 8])
t0 = time.perf_counter()
for k in range({n}): venv.step(acts[k % 8])
print({num_envs} * {n} / (time.perf_counter() - t0))
"""

# the same through SB3's VecEnv interface (what PPO collects from): its info split shows here
_SB3_ADAPTER = """
import time
import gymnasium as gym, numpy as np, nes_env
from nes_env.sb3.vec_env import SB3VecEnv
venv = SB3VecEnv(gym.make_vec({env_id!r}, num_envs={num_envs})); venv.seed(0); venv.reset()
acts = np.random.default_rng(0).uniform(-1, 1, (8, {num_envs}, 2)).astype("f4")
for k in range(100): venv.step(acts[k % 8])
t0 = time.perf_counter()
for k in range({n}): venv.step(acts[k % 8])
print({num_envs} * {n} / (time.perf_counter() - t0))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps (noisier)")
    parser.add_argument("--baseline-tree", default=None,
                        help="another checkout to time the single env against")
    args = parser.parse_args()
    quiet = measure(args.quick)
    goals = interleaved_ratios(2_000 if args.quick else 10_000)
    with busy_machine():
        busy = measure(args.quick)
    print(f"{'':42s} {'quiet':>12s} {'busy':>12s}   busy/quiet")
    for key in quiet:
        ratio = "one at a time" in key
        unit = " x" if ratio else "" if "[us]" in key else " /s"
        form = ",.2f" if ratio else ",.0f"
        print(f"{key:42s} {quiet[key]:12{form}} {busy[key]:12{form}}   "
              f"{busy[key] / quiet[key]:6.2f}{unit}")
    for key, (median, low, high) in goals.items():
        print(f"{key} (quiet, median of 7 interleaved rounds): {median:.2f} "
              f"({low:.2f}-{high:.2f})")
    print(f"out of the lab / state observation, vector 1024 (quiet): "
          f"{quiet['vector env, 1024 out of lab'] / quiet['vector env, 1024 envs']:.2f}")
    print(f"SB3 adapter / vector env, 32 envs: quiet "
          f"{quiet['SB3 adapter, 32 envs'] / quiet['vector env, 32 envs']:.2f}, busy "
          f"{busy['SB3 adapter, 32 envs'] / busy['vector env, 32 envs']:.2f}")
    print(f"vector env, 1024 envs / its step kernel alone: quiet "
          f"{quiet['vector env, 1024 envs'] / quiet['step kernel alone, 1024 rows']:.2f}, busy "
          f"{busy['vector env, 1024 envs'] / busy['step kernel alone, 1024 rows']:.2f} "
          f"(on {get_num_threads()} threads)")
    print(f"reset in turbulence / calm (quiet): Dryden "
          f"{quiet['reset, Dryden [us]'] / quiet['reset, calm [us]']:.2f}, von Karman "
          f"{quiet['reset, von Karman [us]'] / quiet['reset, calm [us]']:.2f}")
    if args.baseline_tree:
        snippets = [(label, _SINGLE_ENV.format(env_id=env_id, kwargs=kwargs, n=20_000))
                    for label, env_id, kwargs in ((V1, V1, {}), (V0, V0, {}),
                                                  (f"{V1} out of lab", V1, OUT_OF_LAB))]
        snippets.append((f"{V1} vector env, 8 envs", _VECTOR_ENV.format(
            env_id=V1, num_envs=8, n=5_000)))
        snippets.append((f"{V1} SB3 adapter, 32 envs", _SB3_ADAPTER.format(
            env_id=V1, num_envs=32, n=1_500)))
        for label, snippet in snippets:
            here, there = alternating(args.baseline_tree, snippet, 3 if args.quick else 5)
            print(f"{label}: {here:,.0f} steps/s here, {there:,.0f} in {args.baseline_tree} "
                  f"(median of alternating rounds): ratio {here / there:.3f}")


if __name__ == "__main__":
    main()
