"""Training throughput of the default configuration on 1 and on 2 torch threads.

Run by hand: ``python benchmarks/bench_training.py [--steps 40960]``. Trains PPO with the
default hyperparameters of ``nes_env/AirfoilNES-v1`` (32 envs, n_steps 128, batch 1024, 10
epochs) in a fresh interpreter per thread count, after one warm-up rollout, and prints
env-steps per second and the ratio of two threads to one (measured in the same run).
Run it once on a quiet machine and once beside other jobs: one thread is the default
because it is reproducible and, on a few cores, also the fastest.
"""

from __future__ import annotations

import argparse
import subprocess
import sys

CHILD = """
import sys, tempfile, time
from pathlib import Path
from training.callbacks import PinnedTorchThreads
from training.config import build_config
from training.run import _new_model, make_vec_env, pin_torch_threads
threads, steps = int(sys.argv[1]), int(sys.argv[2])
pin_torch_threads(threads)
cfg = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                   n_envs=None, quick=False)
with tempfile.TemporaryDirectory() as d:
    venv = make_vec_env(cfg, Path(d))
    model = _new_model(cfg, venv)
    model.learn(4096, callback=PinnedTorchThreads(threads))  # compile, warm up
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False, callback=PinnedTorchThreads(threads))
    print(steps / (time.perf_counter() - t0))
"""


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=40960)
    args = p.parse_args()
    rates = {}
    for threads in (1, 2):
        out = subprocess.run([sys.executable, "-c", CHILD, str(threads), str(args.steps)],
                             capture_output=True, text=True, check=True).stdout
        rates[threads] = float(out.strip().splitlines()[-1])
        print(f"{threads} torch thread(s): {rates[threads]:,.0f} env-steps/s")
    print(f"two threads / one: {rates[2] / rates[1]:.2f}x")


if __name__ == "__main__":
    main()
