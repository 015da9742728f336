"""The closed-loop bifurcation diagram of a trained agent over 12–22 m/s in 0.1 m/s steps,
on a quiet and on a busy machine, against references measured in the same run.

Run by hand: ``python benchmarks/bench_closed_loop.py --run RUN_DIR`` (a ``train.py`` run
of the semi-active task, e.g. the default run). The diagram: 101 speeds from rest at
θ0 = 0.01 and 0.3 rad and swept up and down, 20 s settle + 10 s window each (what
``nes-env bifurcation --policy RUN_DIR --speeds 12:22:0.1`` does). References: the same
diagram of the best passive NES (no policy in the loop: the cost of the wing alone) and of
the agent acting through SB3's ``model.predict`` instead of the lean forward pass. An agent
with memory (a frame stack or RecurrentPPO: ``--run`` of ``--variant sensors-memory`` or
``--algo ppo_lstm``) is timed the same way, each row's memory carried through the sweep —
by the lean pass (``nes_env.sb3.memory``) and by ``predict`` with the state it returns.
Busy: one busy-looping process per core.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from bench_envs import busy_machine

from baselines import resolve_policy
from nes_env.envs.policy import ResolvedPolicy
from nes_env.evaluation.closed_loop import closed_loop_sweep
from nes_env.sb3.memory import FrameStackActor, is_recurrent
from nes_env.sb3.models import load_model

SPEEDS = np.round(np.arange(12.0, 22.0 + 0.05, 0.1), 9)


def _timed(policy) -> float:
    t0 = time.perf_counter()
    closed_loop_sweep(policy, SPEEDS)
    return time.perf_counter() - t0


class _PredictWithState:
    """A recurrent model acting through ``model.predict``, its returned state carried."""

    stateful = True

    def __init__(self, model):
        self.model = model
        self.reset()

    def reset(self) -> None:
        self.state, self.start = None, True

    def __call__(self, obs):
        obs = np.asarray(obs, dtype=np.float32)
        action, self.state = self.model.predict(obs, self.state,
                                                np.full(len(obs), self.start),
                                                deterministic=True)
        self.start = False
        return action


def _through_predict(run: str) -> ResolvedPolicy:
    """The run's agent acting through ``model.predict`` (its folder's model and keywords,
    its memory kept as SB3 keeps it)."""
    lean = resolve_policy(run)
    model = load_model(Path(run) / "best_model.zip")
    if is_recurrent(model):
        act = _PredictWithState(model)
    else:
        def act(obs):
            return model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)[0]
        if isinstance(lean.policy, FrameStackActor):
            act = FrameStackActor(act, lean.policy.n_stack, lean.policy.n_obs)
    return ResolvedPolicy(lean.name, lean.kind, act, lean.env_id, lean.env_kwargs)


def measure(run: str) -> dict[str, float]:
    return {"agent (lean forward pass)": _timed(resolve_policy(run)),
            "agent through model.predict": _timed(_through_predict(run)),
            "best passive NES (no policy)": _timed(resolve_policy("optimized-passive"))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", required=True, help="a train.py run folder (semi-active task)")
    args = p.parse_args()
    # compile, load caches
    closed_loop_sweep(resolve_policy(args.run), SPEEDS[:2], settle=0.1, window=0.1)
    quiet = measure(args.run)
    with busy_machine():
        busy = measure(args.run)
    print(f"diagram: {len(SPEEDS)} speeds, start × 2 amplitudes + up/down × 2, 30 s each")
    print(f"{'':32s} {'quiet [s]':>10s} {'busy [s]':>10s} {'busy/quiet':>11s}")
    for key in quiet:
        print(f"{key:32s} {quiet[key]:10.1f} {busy[key]:10.1f} {busy[key] / quiet[key]:11.2f}")
    ref = "best passive NES (no policy)"
    lean, slow = "agent (lean forward pass)", "agent through model.predict"
    print(f"agent / passive: {quiet[lean] / quiet[ref]:.2f} quiet, {busy[lean] / busy[ref]:.2f}"
          f" busy; predict / lean: {quiet[slow] / quiet[lean]:.2f} quiet, "
          f"{busy[slow] / busy[lean]:.2f} busy")


if __name__ == "__main__":
    main()
