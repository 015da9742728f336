"""Is a taught student limited by its teacher's labels or by its fit? Its disagreement with
the teacher on the states it flies itself, beside the teacher's disagreement with itself.

Run::

    python scripts/teacher_agreement.py --out results/teacher-agreement.json
        --policies runs/EXPERIMENT/seed0 runs/EXPERIMENT/seed0/imitation/round2.zip [...]
        [--envs 32] [--steps 1000] [--seed 12345] [--teacher-seeds 7,8] [--transient 2]

Each policy (a taught ``train.py`` run folder, or a student it saved,
``imitation/round<K>.zip``) flies ``--envs`` episodes side by side in its run's env (the
run's random resets from ``--seed``, an ended episode reset), ``--steps`` control steps,
as a DAgger round flies them. On every state it visits two copies of its run's teacher
(the MPC with the run's ``imitation.teacher_kwargs``), sampling with the two
``--teacher-seeds``, label the action each would take there, each keeping its own plan
as it does when it teaches. The mean squared difference of the two labels, halved, is the
labels' noise: the least squared error a policy of the state alone can have against one
of them (for independent noise of equal spread, ``E(a-b)^2 / 2 = var``). The student's
squared error against the first label set beside it says what is left: near the floor, the
labels limit it (a stronger teacher or less noisy labels would help); far above it, the fit
does (more labels, another input or network). Both are split at ``--transient`` seconds
after each reset (the reset gust and what it sets off; then the residual motion a student
must suppress) and given with a bootstrap interval over the episodes. The teachers'
planning dominates the cost: about 4 minutes of 2 cores for 32 × 1000 steps.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import nes_env  # noqa: F401  (first: the matrix kernels of an AVX2 machine)

# isort: split
import numpy as np
from near_mpc import distinct_integers
from results_file import begin_results, end_results

from baselines import resolve_policy
from baselines.mpc import MPCController
from nes_env.cli.parsing import run_reporting
from nes_env.evaluation.statistics import mean_interval
from nes_env.files import check_output
from nes_env.params import ParameterError, check_count, check_value
from nes_env.sb3.models import RUN_CONFIG, read_run_config
from training.imitation import Imitation

MAX_PAIRS = 1_000_000  # envs × steps per policy: a bounded cost (the teachers plan each)


def taught_run(policy: str) -> Path:
    """The run folder of a taught policy (itself, or the run that saved ``round<K>.zip``)."""
    path = Path(policy)
    run = path.parent.parent if path.suffix == ".zip" else path
    if not (run / RUN_CONFIG).is_file():
        raise ParameterError("policies", policy, "a train.py run folder, or a student "
                             "it saved (RUN/imitation/round<K>.zip)")
    if not (read_run_config(run).get("imitation") or {}):
        raise ParameterError("policies", policy, "a run taught by a teacher (a variant with "
                             "imitation)")
    return run


def planned(policies: list[str]) -> list[tuple[str, object, dict]]:
    """(label, resolved student, teacher keywords) per policy, each checked before any
    flight: taught, stateless (a stacked student's memory is not fed here) and loadable."""
    out = []
    for policy in policies:
        run = taught_run(policy)
        resolved = resolve_policy(policy)
        if getattr(resolved.policy, "stateful", False):
            raise ParameterError("policies", policy, "a student acting on the observation "
                                 "now (no frame stack)")
        # the run's teacher, read and checked as the run's imitation reads it
        teacher = dict(Imitation.from_dict(read_run_config(run)["imitation"]).teacher_kwargs)
        label = (f"{run.parent.name}/{run.name}" if Path(policy).suffix != ".zip"
                 else f"{run.parent.name}/{run.name}@{Path(policy).stem}")
        out.append((label, resolved, teacher))
    return out


def labelled_flight(resolved, teacher_kwargs: dict, envs: int, steps: int, seed: int,
                    teacher_seeds: tuple[int, int]) -> dict[str, np.ndarray]:
    """The student's flight: per step and episode row, its action, both teachers' labels and
    the seconds since the row's reset."""
    import gymnasium as gym
    import torch as th

    venv = gym.make_vec(resolved.env_id, num_envs=envs, vectorization_mode="vector_entry_point",
                        **resolved.env_kwargs).unwrapped
    teachers = [MPCController(env_id=resolved.env_id, env_kwargs=resolved.env_kwargs,
                              seed=s, **teacher_kwargs) for s in teacher_seeds]
    obs, _ = venv.reset(seed=seed)
    dt = venv.task_batch.config.control_dt  # [s]
    n_act = venv.single_action_space.shape[0]
    out = {k: np.empty((steps, envs, n_act)) for k in ("student", "first", "second")}
    out["since_reset"] = np.empty((steps, envs))
    threads = th.get_num_threads()
    try:
        for t in range(steps):
            out["first"][t], out["second"][t] = (tch.act(obs, venv.task_batch) for tch in teachers)
            th.set_num_threads(threads)  # the planner's kernels reset the count torch shares
            action = np.asarray(resolved.policy(obs), dtype=np.float32)
            # the batch counts each row's steps since its reset (reset in the step it ends)
            out["student"][t], out["since_reset"][t] = action, venv.task_batch.steps * dt
            obs, *_ = venv.step(action)
    finally:
        venv.close()
    return out


def agreement(flight: dict[str, np.ndarray], transient: float) -> dict:
    """The squared errors (mean over the action's entries), per phase: the student's against
    the first teacher, the labels' noise (half the teachers' squared difference) and their
    ratio; each a mean over the episode rows with a bootstrap interval over them."""
    student = ((flight["student"] - flight["first"]) ** 2).mean(-1)
    noise = ((flight["first"] - flight["second"]) ** 2).mean(-1) / 2
    out = {}
    for phase, mask in (("all", np.ones_like(student, dtype=bool)),
                        ("transient", flight["since_reset"] < transient),
                        ("settled", flight["since_reset"] >= transient)):
        counts = mask.sum(0)
        rows = counts > 0  # rows that flew the phase at all
        per_row = {k: (np.where(mask, v, 0.0).sum(0)[rows] / counts[rows])
                   for k, v in (("student", student), ("noise", noise))}
        s, n = (mean_interval(per_row[k][None, :]) for k in ("student", "noise"))
        out[phase] = {"pairs": int(counts.sum()), "student_error": s, "label_noise": n,
                      "ratio": s["mean"] / n["mean"] if n["mean"] > 0 else None}
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="the results file (JSON)")
    p.add_argument("--policies", nargs="+", required=True,
                   help="taught train.py run folders or the students they saved")
    p.add_argument("--envs", type=int, default=32, help="episodes flown side by side")
    p.add_argument("--steps", type=int, default=1000, help="control steps of each row")
    p.add_argument("--seed", type=int, default=12345, help="the resets' seed")
    p.add_argument("--teacher-seeds", default="7,8",
                   help="the two teachers' sampling seeds (comma-separated, distinct)")
    p.add_argument("--transient", type=float, default=2.0,
                   help="seconds after a reset counted as its transient [s]")
    p.add_argument("--overwrite", action="store_true")
    args = p.parse_args()
    out = check_output(args.out, overwrite=args.overwrite, name="out", suffix=".json")
    # bad input: one line, before any flight
    envs = check_count("envs", args.envs, 1, 1024)
    steps = check_count("steps", args.steps, 1, 100_000)
    if envs * steps > MAX_PAIRS:
        raise ParameterError("steps", steps, f"at most {MAX_PAIRS // envs} with {envs} envs "
                             f"({MAX_PAIRS:,} labelled states a policy)")
    seed = check_count("seed", args.seed, 0, 2**32 - 1)
    teacher_seeds = distinct_integers("teacher_seeds", args.teacher_seeds, 0, 2**32 - 1)
    if len(teacher_seeds) != 2:
        raise ParameterError("teacher_seeds", args.teacher_seeds, "two distinct seeds")
    transient = check_value("transient", args.transient, low=0.0, high=1e3, unit="s")
    flights = planned(args.policies)
    head, t0, metadata = begin_results("teacher_agreement.py", out)
    rows = []
    for label, resolved, teacher in flights:
        t1 = time.perf_counter()
        flight = labelled_flight(resolved, teacher, envs, steps, seed, tuple(teacher_seeds))
        result = agreement(flight, transient)
        rows.append({"label": label, "teacher_kwargs": teacher, **result,
                     "seconds": round(time.perf_counter() - t1, 1)})
        print(f"{label}: " + "; ".join(
            f"{phase} student {r['student_error']['mean']:.4f}, labels' noise "
            f"{r['label_noise']['mean']:.4f}" for phase, r in result.items()), flush=True)
    doc = {**head, "envs": envs, "steps": steps, "seed": seed, "teacher_seeds": teacher_seeds,
           "transient": transient, "rows": rows}
    end_results(doc, out, t0, metadata, args.overwrite)
    return 0


if __name__ == "__main__":
    code, rc = run_reporting("teacher_agreement.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
