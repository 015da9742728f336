"""The result tables the README and the docs quote, generated from committed results files.

A results file ``results/<name>.json`` is an experiment's report over seeds
(``aggregate.json`` of ``python train.py --seeds ...``: the commit, the machine's CPU
count, the package versions and the wall time are in its ``metadata``) with the command
that produced it. A Markdown page marks where a table of it goes::

    <!-- results NAME SUITE [per-seed] -->
    ... (generated: do not edit) ...
    <!-- /results -->

Run:

- ``python scripts/results_tables.py add EXPERIMENT_DIR --name NAME --command "..."``:
  copy an experiment's report into ``results/NAME.json`` (refused if it exists, unless
  ``--overwrite``);
- ``python scripts/results_tables.py write``: regenerate every marked table in README.md and
  docs/*.md from its results file, and each results file's performance profile as
  ``docs/figures/<name>-profile.png``;
- ``python scripts/results_tables.py check``: exit 1, naming the page and the table, if a
  marked table differs from its results file (``tests/test_results.py`` runs this check).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from nes_env.cli.parsing import run_reporting  # noqa: E402
from nes_env.files import check_output, write_text  # noqa: E402
from nes_env.params import ParameterError  # noqa: E402
from training.aggregate import headline_table, profile_plot, seed_table  # noqa: E402

RESULTS = ROOT / "results"
PAGES = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
BLOCK = re.compile(r"(?P<open><!-- results (?P<name>[\w.-]+) (?P<suite>[\w-]+)"
                   r"(?P<seeds> per-seed)? -->\n)(?P<body>.*?)(?P<close><!-- /results -->)",
                   re.S)


def load_result(name: str, folder: Path = RESULTS) -> dict:
    path = folder / f"{name}.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError("results", name, f"a results file ({path} is missing)") from None


def render(match: re.Match, folder: Path = RESULTS) -> str:
    """The table a marker asks for, from its results file."""
    result = load_result(match["name"], folder)
    agg = result["aggregate"]
    if match["suite"] not in agg["suites"]:
        raise ParameterError("suite", match["suite"], f"a suite of results/{match['name']}.json: "
                             + ", ".join(agg["suites"]))
    table = seed_table if match["seeds"] else headline_table
    m = agg["metadata"]
    source = (f"_Generated from `results/{match['name']}.json` (`{result['command']}`, "
              f"commit {m['commit']}, {m['cpu_count']} CPUs) by `python "
              f"scripts/results_tables.py write`._\n")
    return table(agg, match["suite"]) + "\n" + source


def regenerate(text: str, folder: Path = RESULTS) -> str:
    return BLOCK.sub(lambda m: m["open"] + render(m, folder) + m["close"], text)


def stale_blocks(pages=PAGES, folder: Path = RESULTS) -> list[str]:
    """'page: NAME SUITE' for every marked table that differs from its results file."""
    out = []
    for page in pages:
        text = page.read_text()
        for m in BLOCK.finditer(text):
            if m["body"] != render(m, folder):
                out.append(f"{page.relative_to(ROOT)}: {m['name']} {m['suite']}"
                           + (" per-seed" if m["seeds"] else ""))
    return out


def _add(args) -> int:
    source = Path(args.experiment) / "aggregate.json"
    try:
        aggregate = json.loads(source.read_text())
    except FileNotFoundError:
        raise ParameterError("experiment", args.experiment, "an experiment folder with "
                             "aggregate.json (python train.py --seeds ...)") from None
    out = RESULTS / f"{args.name}.json"
    check_output(out, overwrite=args.overwrite, name="name")
    doc = {"name": args.name, "command": args.command, "aggregate": aggregate}
    write_text(out, json.dumps(doc, indent=1) + "\n", overwrite=args.overwrite)
    print(f"wrote {out.relative_to(ROOT)}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="action", required=True)
    add = sub.add_parser("add", help="copy an experiment's aggregate.json into results/")
    add.add_argument("experiment")
    add.add_argument("--name", required=True, type=str)
    add.add_argument("--command", required=True, help="the command that produced it")
    add.add_argument("--overwrite", action="store_true")
    sub.add_parser("write", help="regenerate the marked tables of README.md and docs/*.md")
    sub.add_parser("check", help="exit 1 if a marked table differs from its results file")
    args = p.parse_args(argv)
    if args.action == "add":
        if not re.fullmatch(r"[\w.-]+", args.name):
            raise ParameterError("name", args.name, "letters, digits, '.', '_' or '-'")
        return _add(args)
    if args.action == "write":
        for path in sorted(RESULTS.glob("*.json")):
            figure = ROOT / "docs" / "figures" / f"{path.stem}-profile.png"
            profile_plot(load_result(path.stem)["aggregate"], figure)
            print(f"wrote {figure.relative_to(ROOT)}")
        for page in PAGES:
            text = page.read_text()
            new = regenerate(text)
            if new != text:
                write_text(page, new, overwrite=True)
                print(f"wrote {page.relative_to(ROOT)}")
        return 0
    stale = stale_blocks()
    for line in stale:
        print(f"stale: {line}", file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    code, rc = run_reporting("results_tables.py", main)  # bad input: one line, exit 2
    sys.exit(code if code is not None else rc)
