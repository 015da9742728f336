"""Training throughput of the default configuration on 1 and on 2 torch threads, and of
the agents with memory on 1.

Run by hand: ``python benchmarks/bench_training.py [--steps 40960]``. Trains PPO with the
default hyperparameters of ``nes_env/AirfoilNES-v1`` (32 envs, n_steps 128, batch 1024, 10
epochs) in a fresh interpreter per thread count, after one warm-up rollout, and prints
env-steps per second and the ratio of two threads to one (measured in the same run).
Run it once on a quiet machine and once beside other jobs: one thread is the default
because it is reproducible and, on a few cores, also the fastest. Then, on one thread, the
sensor agents with memory — PPO fed its last 8 observations (``--variant
sensors-memory``) and RecurrentPPO (``--algo ppo_lstm --variant sensors``, its own
hyperparameters) — as ratios to the default's rate.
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
algo, variant = (sys.argv[3] or None), (sys.argv[4] or None)
pin_torch_threads(threads)
cfg = build_config(algo=algo, env="semi-active", seed=0, device="cpu", timesteps=None,
                   n_envs=None, quick=False, variant=variant)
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

    def rate(threads: int, algo: str = "", variant: str = "") -> float:
        out = subprocess.run([sys.executable, "-c", CHILD, str(threads), str(args.steps),
                              algo, variant], capture_output=True, text=True,
                             check=True).stdout
        return float(out.strip().splitlines()[-1])

    rates = {}
    for threads in (1, 2):
        rates[threads] = rate(threads)
        print(f"{threads} torch thread(s): {rates[threads]:,.0f} env-steps/s")
    print(f"two threads / one: {rates[2] / rates[1]:.2f}x")
    for label, algo, variant in (("PPO, 8 stacked sensor observations", "ppo",
                                  "sensors-memory"),
                                 ("RecurrentPPO (LSTM), sensors", "ppo_lstm", "sensors")):
        r = rate(1, algo, variant)
        print(f"{label}: {r:,.0f} env-steps/s, {r / rates[1]:.2f}x the default's")


if __name__ == "__main__":
    main()
