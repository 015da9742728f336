"""Golden rollouts: fingerprints of what every registered id (and the kernels and the passive
evaluation under them) computes, so that a change made for speed can be shown to leave every
number unchanged bit for bit.

Run: ``python scripts/golden_rollouts.py check`` (compare with the shipped
``tests/golden_rollouts.json``; exit 1 naming each case that differs) or ``write
[--overwrite]`` (only for a change that is meant to change numbers, with a new id version).
``tests/test_golden.py`` runs the check.

Each case flies a fixed, seeded sequence (random actions from their own generator, resets
with fixed seeds) and records every observation, reward, flag and info value. A case's
fingerprint is the SHA-256 of those arrays as float64 bytes: equal fingerprints are equal
numbers, bit for bit. Bit-for-bit equality holds on the machine kind that wrote the file,
and on any x86-64 machine with AVX2 whose process imported nes_env before numpy
(:mod:`nes_env.portable` pins OpenBLAS to the AVX2 kernels; this script does). Otherwise
numpy's OpenBLAS chooses its kernels by CPU (AVX-512's round differently), so the file
also keeps the fingerprints of other CPU kinds (``cpu_kinds``, by their features), each
added by ``python scripts/golden_rollouts.py add-cpu`` on such a machine only when every
array's sum agrees with the writer's to 1e-7 relative (a rollout from a random state in
von Kármán turbulence differs by 7e-9 on AVX-512: SIMD rounding grows over 300 steps).
On a kind the file does not know the check falls back to those sums, and says so.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# nes_env before numpy: the matrix kernels of an AVX2 machine (nes_env.portable)
import nes_env  # noqa: E402

# isort: split
import numpy as np  # noqa: E402

GOLDEN = ROOT / "tests" / "golden_rollouts.json"
# CPU features that select numerical code paths (numpy's dispatch; glibc's FMA variants)
_FEATURES = ("FMA3", "AVX2", "AVX512F", "AVX512_SKX")
RELATIVE_TOLERANCE = 1e-7  # sums on another CPU kind (7.3e-9 measured on AVX-512)
LAB = {"observation": "sensors", "sensor_noise": 0.01, "observation_delay": 2}


def cpu_features() -> list[str]:
    """The features of the kind whose numbers this process computes: an AVX-512 CPU whose
    matrix kernels are pinned to AVX2's (:data:`nes_env.portable.PINNED`) computes an AVX2
    machine's."""
    from numpy._core._multiarray_umath import __cpu_features__

    found = [f for f in _FEATURES if __cpu_features__.get(f)]
    return [f for f in found if not f.startswith("AVX512")] if nes_env.portable.PINNED else found


def _single_env(env_id: str, n_steps: int = 300, seed: int = 7, **kwargs) -> dict:
    import gymnasium as gym

    import nes_env  # noqa: F401

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(env_id, **kwargs)
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=seed)
    rows = {"obs": [obs], "reward": [], "flags": [], "info": [_numbers(info)]}
    resets = 0
    for _ in range(n_steps):
        action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        rows["obs"].append(obs)
        rows["reward"].append(reward)
        rows["flags"].append((terminated, truncated))
        rows["info"].append(_numbers(info))
        if terminated or truncated:
            resets += 1
            obs, info = env.reset(seed=seed + resets)
            rows["obs"].append(obs)
            rows["info"].append(_numbers(info))
    return rows


def _numbers(info: dict) -> list[float]:
    """The numeric values of an info dict in key order (names hashed with them)."""
    return [float(v) for v in info.values() if isinstance(v, int | float | np.number)] + [
        float(len(str(k) + str(v))) for k, v in info.items() if isinstance(v, str)]


def _vector_env(n_steps: int = 120, **kwargs) -> dict:
    import gymnasium as gym

    import nes_env  # noqa: F401

    venv = gym.make_vec("nes_env/AirfoilNES-v1", num_envs=4,
                        vectorization_mode="vector_entry_point", **kwargs)
    rng = np.random.default_rng(1)
    obs, info = venv.reset(seed=11)
    rows = {"obs": [obs], "reward": [], "flags": [], "info": [_vector_numbers(info)]}
    for _ in range(n_steps):
        obs, reward, terminated, truncated, info = venv.step(
            rng.uniform(-1.0, 1.0, venv.action_space.shape).astype(np.float32))
        rows["obs"].append(obs)
        rows["reward"].append(reward)
        rows["flags"].append(np.stack([terminated, truncated]))
        rows["info"].append(_vector_numbers(info))
    return rows


def _vector_numbers(info: dict) -> np.ndarray:
    return np.concatenate([np.asarray(v, dtype=np.float64).ravel() for k, v in info.items()
                           if not k.startswith("_") and isinstance(v, np.ndarray)
                           and v.dtype.kind in "fiub"])


def _design_env(env_id: str) -> dict:
    import gymnasium as gym

    import nes_env  # noqa: F401

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(env_id)
    rng = np.random.default_rng(2)
    rows = {"obs": [], "reward": [], "info": []}
    for seed in range(4):
        obs, _ = env.reset(seed=100 + seed)
        _, reward, _, _, info = env.step(
            rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32))
        rows["obs"].append(obs)
        rows["reward"].append(reward)
        rows["info"].append(_numbers(info))
    return rows


def _passive_evaluation() -> dict:
    from nes_env.evaluation.evaluate import passive_rollouts
    from nes_env.evaluation.suites import load_suite
    from nes_env.params import NESParams

    scenarios, _ = load_suite("test")
    nes = NESParams(mass_ratio=0.05, location=-0.3, k_n2=5e4, C_y2=0.4)
    rows: dict[str, list] = {"states": [], "infos": [], "rewards": [], "returns": []}
    for r in passive_rollouts(nes, scenarios[::4]):
        rows["states"].append(r.states)
        rows["infos"].append(r.infos)
        rows["rewards"].append(r.rewards)
        rows["returns"].append([r.total_reward, r.status])
    return rows


def _kernels() -> dict:
    from nes_env.integrate import advance, simulate, simulate_batch
    from nes_env.params import NESParams, System, wing_preset

    system = System(wing_preset("subcritical"), NESParams())
    traj = simulate(system, 18.4, [0.0, 0.1, 0.0, 0.0, 0.0, 0.0], 5.0,
                    gust=lambda t: 0.5 * np.sin(3.0 * t))
    params = np.stack([system.pack(u) for u in (17.5, 18.4, 19.5, 26.0)])
    batch = simulate_batch(params, [0.0, 0.2, 0.0, 0.0, 0.0, 0.0], 3.0, record_every=10)
    y = np.array([0.003, 0.05, 0.002, 0.01, 0.2, 0.0])
    advance(y, system.pack(18.4), 1e-3, 10)
    small = System(wing_preset("subcritical"), NESParams(), model="small-angle")
    y_small = np.array([0.003, 0.05, 0.002, 0.01, 0.2, 0.0])
    advance(y_small, small.pack(18.4), 1e-3, 1000)
    return {"trajectory": [traj.states], "batch": [batch.records, batch.steps], "advance": [y],
            "small_angle": [y_small]}


def cases() -> dict[str, Callable[[], dict]]:
    """Every case by name: each registered id and the paths a speed change could alter."""
    from nes_env.envs import DESIGN_VERSIONS, SEMI_ACTIVE_VERSIONS

    out: dict[str, Callable[[], dict]] = {}
    for env_id in SEMI_ACTIVE_VERSIONS:
        out[env_id] = lambda env_id=env_id: _single_env(env_id)
    v1 = "nes_env/AirfoilNES-v1"
    out[f"{v1} out of the lab"] = lambda: _single_env(v1, **LAB)
    out[f"{v1} turbulence, gusts, spread wing"] = lambda: _single_env(
        v1, turbulence="dryden", gust_schedule=[(1.0, 2.0, 1.5)], wing_uncertainty=0.1)
    out[f"{v1} von Karman, random state, gust observed"] = lambda: _single_env(
        v1, turbulence="von_karman", reset_mode="random_state", observe_gust=True,
        observe_nes=False)
    out[f"{v1} ideal, damping only, horizon 200"] = lambda: _single_env(
        v1, n_steps=450, actuation="ideal", tunable=("damping",), horizon_steps=200,
        max_episode_steps=200)
    out["vector env"] = _vector_env
    out["vector env out of the lab, turbulence"] = lambda: _vector_env(turbulence="dryden",
                                                                       **LAB)
    for env_id in DESIGN_VERSIONS:
        out[env_id] = lambda env_id=env_id: _design_env(env_id)
    out["passive evaluation"] = _passive_evaluation
    out["kernels"] = _kernels
    return out


def fingerprint(rows: dict) -> dict:
    """SHA-256 of every array as float64 bytes, and each array's sum (for the fallback)."""
    digest = hashlib.sha256()
    sums = {}
    for key in sorted(rows):
        parts = [np.asarray(a, dtype=np.float64).ravel() for a in rows[key]]
        flat = np.concatenate(parts) if parts else np.empty(0)
        digest.update(key.encode())
        digest.update(np.ascontiguousarray(flat).tobytes())
        sums[key] = float(np.sum(np.abs(flat))), int(flat.size)
    return {"sha256": digest.hexdigest(), "sums": sums}


def compute(names: list[str] | None = None) -> dict:
    chosen = cases()
    return {name: fingerprint(make()) for name, make in chosen.items()
            if names is None or name in names}


def cpu_key(features: list[str]) -> str:
    return ",".join(features)


def fingerprints_for(golden: dict, features: list[str]) -> dict | None:
    """The cases' fingerprints on a CPU with these features: the writer's, or those added
    for its kind (``cpu_kinds``); None for a kind the file does not know."""
    if golden["cpu_features"] == features:
        return {name: case["sha256"] for name, case in golden["cases"].items()}
    return golden.get("cpu_kinds", {}).get(cpu_key(features))


def compare(golden: dict, now: dict, fingerprints: dict | None) -> list[str]:
    """The cases that differ (a line each): by ``fingerprints`` (case → SHA-256, see
    :func:`fingerprints_for`) where given, else by sums to ``RELATIVE_TOLERANCE``."""
    problems = []
    for name, want in golden["cases"].items():
        got = now.get(name)
        if got is None:
            problems.append(f"{name}: not computed")
        elif fingerprints is not None and got["sha256"] != fingerprints[name]:
            worst = max((abs(got["sums"][k][0] - v[0]) / max(abs(v[0]), 1e-300), k)
                        for k, v in want["sums"].items())
            problems.append(f"{name}: not bit for bit (largest relative change of a sum "
                            f"{worst[0]:.1e}, in {worst[1]})")
        elif fingerprints is None:
            for k, (value, size) in want["sums"].items():
                g, n = got["sums"][k]
                if n != size or abs(g - value) > RELATIVE_TOLERANCE * max(abs(value), 1e-300):
                    problems.append(f"{name}: {k} sum {g!r} != {value!r} ({n} vs {size} values)")
    return problems


def add_cpu(golden: dict, now: dict, features: list[str]) -> list[str]:
    """Add this CPU kind's fingerprints to ``golden`` (in place) if every sum agrees with the
    writer's to the tolerance; the problems otherwise (nothing added)."""
    if golden["cpu_features"] == features:
        return [f"this CPU's features {features} are the writer's: nothing to add"]
    problems = compare(golden, now, None)
    if not problems:
        golden.setdefault("cpu_kinds", {})[cpu_key(features)] = {
            name: now[name]["sha256"] for name in golden["cases"]}
    return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("check", "write", "add-cpu"))
    parser.add_argument("--overwrite", action="store_true", help="replace the shipped file")
    args = parser.parse_args(argv)
    if args.command == "write":
        if GOLDEN.exists() and not args.overwrite:
            parser.exit(2, f"{GOLDEN} exists: pass --overwrite to replace it\n")
        from nes_env.files import write_text

        data = {"cpu_features": cpu_features(), "cases": compute()}
        write_text(GOLDEN, json.dumps(data, indent=1) + "\n", overwrite=True)
        print(f"wrote {len(data['cases'])} cases to {GOLDEN.relative_to(ROOT)}")
        return 0
    golden = json.loads(GOLDEN.read_text())
    if args.command == "add-cpu":  # this CPU kind's fingerprints, if its sums agree
        from nes_env.files import write_text

        problems = add_cpu(golden, compute(), cpu_features())
        for line in problems:
            print(line)
        if problems:
            return 1
        write_text(GOLDEN, json.dumps(golden, indent=1) + "\n", overwrite=True)
        print(f"added the fingerprints of {cpu_features()} to {GOLDEN.relative_to(ROOT)}")
        return 0
    fingerprints = fingerprints_for(golden, cpu_features())
    problems = compare(golden, compute(), fingerprints)
    how = "bit for bit" if fingerprints is not None else (
        f"to {RELATIVE_TOLERANCE:g} (this CPU's features {cpu_features()} are not among the "
        f"file's: {golden['cpu_features']}, {sorted(golden.get('cpu_kinds', {}))})")
    return report(problems, len(golden["cases"]), how)


def report(problems: list[str], n_cases: int, how: str) -> int:
    """Print each case that differs and the count that agree; the exit status (1: some
    differ)."""
    for line in problems:
        print(line)
    print(f"{n_cases - len(problems)} of {n_cases} cases agree {how}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
