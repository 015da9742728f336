"""Golden training: fingerprints of how the default training run starts, per CPU kind, so
that a change to the code or to the libraries' settings that would change every trained
number on record is caught.

Run: ``python scripts/golden_training.py check`` (exit 1 naming each case that differs; 0
with a note on a CPU kind the file does not know) or ``add`` (this kind's fingerprints;
``--overwrite`` to replace them, only for a change meant to change the numbers).
``tests/test_golden.py`` runs the check.

Two cases, the seed-0 run of ``python train.py``'s default variant: the PPO policy's
parameters as SB3 initialises them (orthogonal initialisation: LAPACK's QR in torch's
MKL), and the student after the smoke-sized imitation ``--quick`` teaches (the labels of
the variant's MPC, its objective and prediction kept; the cloning fit's Adam steps).
Unlike the env's rollouts (``golden_rollouts.py``), training is bit for bit
per CPU kind only: torch's MKL chooses its code path by CPU, and no setting of it
reproduces another kind's default (:mod:`nes_env.portable`). A kind is the CPU's model
name and the SIMD features that select numerical code paths.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

import nes_env  # noqa: E402, F401  (first: numpy's kernels pinned as for every command)

# isort: split
from golden_rollouts import cpu_features, cpu_key, report  # noqa: E402

from nes_env.portable import cpu_kind  # noqa: E402

GOLDEN = ROOT / "tests" / "golden_training.json"


def kind() -> str:
    """This CPU's kind: its model name and the features that select code paths."""
    return f"{cpu_kind()['model']}; {cpu_key(cpu_features())}"


def _digest(policy) -> str:
    h = hashlib.sha256()
    for name, value in policy.state_dict().items():
        h.update(name.encode())
        h.update(value.detach().cpu().numpy().tobytes())
    return h.hexdigest()


def compute() -> dict[str, str]:
    """The cases' SHA-256 (module doc)."""
    from training.config import build_config, command_line_variant, resolve_env_kwargs
    from training.imitation import Imitation, imitate, quick_imitation
    from training.run import _new_model, make_vec_env, pin_torch_threads

    cfg = build_config(algo=None, env="semi-active", seed=0, device="cpu", timesteps=None,
                       n_envs=None, quick=False,  # python train.py: its default variant
                       variant=command_line_variant(None, None, "semi-active"))
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pin_torch_threads(cfg.torch_threads)  # as training.run.train does, whatever ran before
        venv = make_vec_env(cfg, Path(tmp))
        model = _new_model(cfg, venv)
        out = {"initial policy": _digest(model.policy)}
        spec = Imitation.from_dict(quick_imitation(cfg.imitation))  # what --quick teaches
        imitate(model, spec, cfg.env_id, resolve_env_kwargs(cfg.env_kwargs), cfg.seed,
                torch_threads=cfg.torch_threads, frame_stack=cfg.frame_stack)
        out["student after a smoke-sized imitation"] = _digest(model.policy)
        venv.close()
    return out


def compare(golden: dict, now: dict[str, str], key: str) -> list[str] | None:
    """The cases that differ from this kind's (a line each); None for an unknown kind."""
    want = golden["kinds"].get(key)
    if want is None:
        return None
    return [f"{name}: not bit for bit" if name in now else f"{name}: not computed"
            for name, sha in want.items() if now.get(name) != sha]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("check", "add"))
    parser.add_argument("--overwrite", action="store_true", help="replace this kind's")
    args = parser.parse_args(argv)
    golden = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {"kinds": {}}
    key, now = kind(), compute()
    if args.command == "add":
        if key in golden["kinds"] and not args.overwrite:
            parser.exit(2, f"{GOLDEN.name} has this kind ({key}): pass --overwrite to "
                           "replace its fingerprints\n")
        from nes_env.files import write_text

        golden["kinds"][key] = now
        write_text(GOLDEN, json.dumps(golden, indent=1) + "\n", overwrite=True)
        print(f"wrote the fingerprints of {key} to {GOLDEN.relative_to(ROOT)}")
        return 0
    problems = compare(golden, now, key)
    if problems is None:
        print(f"no fingerprints of this CPU kind ({key}) in {GOLDEN.name}: known are "
              f"{sorted(golden['kinds'])}")
        return 0
    return report(problems, len(now), f"bit for bit ({key})")


if __name__ == "__main__":
    sys.exit(main())
