"""The result tables the README and the docs quote equal their committed results files."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("results_tables",
                                                  ROOT / "scripts" / "results_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_marked_table_equals_its_results_file():
    tables = _script()
    readme = (ROOT / "README.md").read_text()
    headline = list(tables.BLOCK.finditer(readme))
    assert headline, "the README's headline table is generated from a results file"
    for m in headline:
        result = tables.load_result(m["name"])
        meta = result["aggregate"]["metadata"]
        assert meta["commit"] and meta["cpu_count"] and meta["packages"]["torch"]
        assert meta["wall_seconds"] is not None and result["command"].startswith("python ")
    assert tables.stale_blocks() == []


def test_an_edited_number_is_caught(tmp_path):
    tables = _script()
    readme = (ROOT / "README.md").read_text()
    m = next(tables.BLOCK.finditer(readme))
    body = m["body"]
    digit = re.search(r"\d", body.split("\n", 2)[2])  # in the first row of numbers
    start = m.start("body") + len(body.split("\n", 2)[0]) + 1 + \
        len(body.split("\n", 2)[1]) + 1 + digit.start()
    edited = readme[:start] + str((int(readme[start]) + 1) % 10) + readme[start + 1:]
    page = tmp_path / "README.md"
    page.write_text(edited)
    tables.ROOT = tmp_path  # report the page relative to its folder
    assert tables.stale_blocks(pages=[page]) == [f"README.md: {m['name']} {m['suite']}"]
    assert tables.regenerate(edited) == readme


def test_a_marker_naming_a_missing_file_or_suite_is_one_clear_error(tmp_path):
    tables = _script()
    page = tmp_path / "page.md"
    page.write_text("<!-- results no-such-result test -->\n<!-- /results -->\n")
    with pytest.raises(ValueError, match="no-such-result"):
        tables.stale_blocks(pages=[page])
    name = next(p.stem for p in (ROOT / "results").glob("*.json"))
    suites = json.loads((ROOT / "results" / f"{name}.json").read_text())["aggregate"]["suites"]
    assert "train" not in suites
    page.write_text(f"<!-- results {name} train -->\n<!-- /results -->\n")
    with pytest.raises(ValueError, match="suite"):
        tables.stale_blocks(pages=[page])
