"""The evaluation commands of ``nes-env``: ``evaluate``, ``compare`` and ``search`` (also
``python -m baselines evaluate | compare | search``)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from baselines import baseline_names, resolve_policy
from baselines.configs import all_config_names, env_keywords, save_config
from baselines.policies import CONTROLLERS

from ..envs import SEMI_ACTIVE_ID
from ..evaluation.evaluate import evaluate
from ..evaluation.report import comparison_chart, markdown_table, write_json
from ..files import OutputError, write_text
from ..params import ParameterError
from .parsing import OneLineParser, integer, output_path, quiet_pipe, real, run_command

__all__ = ["build_parser", "main"]


def _env_kwargs(text: str | None) -> dict:
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise ParameterError("env_kwargs", text, f"a JSON object ({err})") from None
    if not isinstance(value, dict):
        raise ParameterError("env_kwargs", text, "a JSON object")
    try:
        kwargs = env_keywords(value)
    except ParameterError as err:
        raise ValueError(f"--env-kwargs: {err}") from None
    # checked now, not after an evaluation: every keyword the task knows must be valid
    from ..envs.design import DESIGN_ONLY_KEYWORDS
    from ..tasks.config import EnvConfig

    try:
        EnvConfig.from_kwargs(**{k: v for k, v in kwargs.items()
                                 if k not in DESIGN_ONLY_KEYWORDS})
    except ParameterError as err:  # an env keyword, not an option of this command
        raise ValueError(f"--env-kwargs: {err}") from None
    return kwargs


def _cmd_evaluate(args) -> int:
    out = output_path("json", args.json, args.overwrite)
    record = output_path("record", args.record, args.overwrite, ".rrd")
    ev = evaluate(resolve_policy(args.policy, args.normalization), args.suite,
                  suite_path=args.suite_file,
                  env_kwargs=_env_kwargs(args.env_kwargs), env_id=args.env_id,
                  keep_rollouts=record is not None)
    if ev.note:
        print(f"note: {ev.note}", file=sys.stderr)
    print(markdown_table([ev]), end="")
    if out:
        write_json(out, [ev], overwrite=args.overwrite)
        print(f"wrote {out}")
    if record:
        ev.record(record, overwrite=args.overwrite)
        print(f"wrote {record}")
    return 0


def _cmd_compare(args) -> int:
    out_dir = Path(args.out) if args.out else None
    if out_dir is not None:
        if out_dir.exists() and not out_dir.is_dir():
            raise OutputError("out", out_dir, "a folder path (this is a file)")
        for name in ("results.md", "results.json", "comparison.png"):
            output_path("out", str(out_dir / name), args.overwrite)
    names = baseline_names() if args.policies is None else args.policies
    if not names or len(set(names)) != len(names):
        raise ParameterError("policies", " ".join(names), "one or more distinct policy names "
                             "or files (leave --policies out for every named baseline)")
    evals = [evaluate(resolve_policy(name), args.suite, suite_path=args.suite_file,
                      env_kwargs=_env_kwargs(args.env_kwargs)) for name in names]
    table = markdown_table(evals)
    print(table, end="")
    if out_dir is not None:
        write_text(out_dir / "results.md", table, overwrite=args.overwrite)
        write_json(out_dir / "results.json", evals, overwrite=args.overwrite)
        comparison_chart(out_dir / "comparison.png", evals, overwrite=args.overwrite)
        print(f"wrote {out_dir}/results.md, results.json, comparison.png")
    return 0


def _cmd_search(args) -> int:
    out = output_path("out", args.out, args.overwrite)
    if args.law:
        return _search_law(args, out)
    from baselines.search import search_passive

    executor = None
    if args.dask:
        executor = _dask_executor(args.dask)
    elif args.workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # spawn, not fork: numba's OpenMP threads make forking unsafe
        executor = ProcessPoolExecutor(args.workers,
                                       mp_context=multiprocessing.get_context("spawn"))
    try:
        mass_ratio = None if args.search_mass else args.mass_ratio
        result = search_passive(args.suite, mass_ratio=mass_ratio,
                                mass_penalty=args.mass_penalty, maxiter=args.maxiter,
                                popsize=args.popsize, seed=args.seed, suite_path=args.suite_file,
                                executor=executor, env_kwargs=_env_kwargs(args.env_kwargs))
    finally:
        if executor is not None and hasattr(executor, "shutdown"):
            executor.shutdown()
    print(f"best NES: {result.nes}")
    print(f"objective {result.objective:.5f} after {result.evaluations} evaluations "
          f"in {result.seconds:.1f} s")
    if out:
        save_config(out, args.name or out.stem, result.nes, result.provenance,
                    overwrite=args.overwrite)
        print(f"wrote {out}")
    return 0


def _dask_executor(address: str, timeout: float = 10.0):
    """An executor on the Dask scheduler at ``address``, or one line saying none answers."""
    from distributed import Client

    try:
        return Client(address, timeout=timeout).get_executor()
    except (OSError, TimeoutError, ValueError) as err:
        raise ParameterError("dask", address, f"the address of a running Dask scheduler "
                             f"(none answered within {timeout:g} s: {type(err).__name__})"
                             ) from None


def _search_law(args, out: Path | None) -> int:
    """Tune a classical semi-active law's gains at a named NES placement."""
    from baselines.configs import placement_kwargs, save_document
    from baselines.semi_active import search_law

    env_kwargs = {**placement_kwargs(args.placement), **_env_kwargs(args.env_kwargs)}
    result = search_law(args.law, args.suite, env_kwargs=env_kwargs, env_id=args.env_id,
                        maxiter=args.maxiter, popsize=args.popsize, seed=args.seed,
                        suite_path=args.suite_file)
    print(f"best {args.law} gains: {result.gains}")
    print(f"objective {result.objective:.5f} after {result.evaluations} evaluations "
          f"in {result.seconds:.1f} s")
    if out:
        doc = result.as_config(env_kwargs, args.env_id)
        doc["name"] = args.name or out.stem
        doc["provenance"]["placement"] = args.placement
        save_document(out, doc, overwrite=args.overwrite)
        print(f"wrote {out}")
    return 0


def build_parser(prog: str = "nes-env") -> argparse.ArgumentParser:
    parser = OneLineParser(prog=prog, description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    def common(p):
        p.add_argument("--suite", default="test", help="suite name in the suite file")
        p.add_argument("--suite-file", default=None,
                       help="suite JSON (default: the shipped nes_env/evaluation/suites/v3.json)")
        p.add_argument("--env-kwargs", default=None,
                       help="JSON object of env keyword arguments (they update the policy's "
                            "own: a run's or a law's)")
        p.add_argument("--overwrite", action="store_true", help="replace existing outputs")

    p = sub.add_parser("evaluate", help="evaluate one policy on a suite")
    p.add_argument("--policy", required=True,
                   help="a baseline name (" + ", ".join([*all_config_names(), *CONTROLLERS])
                        + "), a config "
                        ".json, a train.py run folder, an rl_zoo3 experiment folder "
                        "(logs/<algo>/<env>_<n>), or an SB3 model .zip")
    p.add_argument("--normalization", default=None, metavar="PKL",
                   help="a VecNormalize file for a model's observations (default: the one in "
                        "its run or rl_zoo3 folder, or a vecnormalize.pkl beside a bare zip)")
    p.add_argument("--env-id", default=None,
                   help="the semi-active task an active policy acts in (default: the "
                        f"policy's own, else {SEMI_ACTIVE_ID})")
    p.add_argument("--json", default=None, help="write the per-episode results as JSON")
    p.add_argument("--record", default=None, help="record every episode to a rerun .rrd file")
    common(p)
    p.set_defaults(run=_cmd_evaluate)

    p = sub.add_parser("compare", help="evaluate every baseline and print the table")
    p.add_argument("--policies", nargs="*", default=None, help="default: every named config")
    p.add_argument("--out", default=None,
                   help="folder for results.md, results.json, comparison.png")
    common(p)
    p.set_defaults(run=_cmd_compare)

    p = sub.add_parser("search", help="differential-evolution search for the best passive NES "
                                      "(or a semi-active law's gains, --law)")
    p.add_argument("--law", choices=("groundhook", "switched-stiffness"), default=None,
                   help="tune this semi-active law instead of a passive NES")
    p.add_argument("--placement", default="optimized-passive",
                   help="--law: the NES configuration whose mass, location and initial "
                        "settings the law acts on (default optimized-passive)")
    p.add_argument("--env-id", default=SEMI_ACTIVE_ID,
                   help=f"--law: the semi-active task (default {SEMI_ACTIVE_ID})")
    p.add_argument("--mass-ratio", type=real(0.0, 1.0, low_open=True), default=0.05,
                   help="fixed m2/m1 in (0, 1] (default 0.05)")
    p.add_argument("--search-mass", action="store_true", help="search the mass ratio too")
    p.add_argument("--mass-penalty", type=real(0.0, 1e6), default=2.0,
                   help="payload penalty per unit m2/m1 (default 2)")
    p.add_argument("--maxiter", type=integer(1, 1000), default=30,
                   help="generations, in [1, 1000] (default 30)")
    p.add_argument("--popsize", type=integer(2, 100), default=12,
                   help="population per variable, in [2, 100] (default 12)")
    p.add_argument("--seed", type=integer(0, 2**32 - 1), default=0)
    p.add_argument("--workers", type=integer(1, 256), default=1, help="local worker processes")
    p.add_argument("--dask", default=None, help="address of a Dask scheduler to run on")
    p.add_argument("--out", default=None, help="save the configuration (JSON)")
    p.add_argument("--name", default=None, help="configuration name (default: file stem)")
    common(p)
    p.set_defaults(run=_cmd_search, suite="train")
    return parser


@quiet_pipe
def main(argv: Sequence[str] | None = None, prog: str = "nes-env") -> int:
    """Run one evaluation command (``argv`` starts with its name)."""
    code, result, _ = run_command(build_parser(prog), argv, prog)
    return result if code is None else code

