"""The head and the end every results script (`results/*.json`) shares.

`begin_results` is taken at the start, so the metadata names the commit whose code ran and
the wall time covers the whole computation; `end_results` stamps that time, writes the file
atomically (never over a file the user wrote, unless ``--overwrite``) and says where.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from nes_env.files import write_text
from training.aggregate import run_metadata


def begin_results(script: str, out, argv=None) -> tuple[dict, float, dict]:
    """A results file's head (its name; the command that writes it, without --overwrite),
    the start time, and the metadata of the code that runs (taken now, at the start)."""
    given = sys.argv[1:] if argv is None else argv
    head = {"name": Path(out).stem, "command": f"python scripts/{script} "
            + " ".join(a for a in given if a != "--overwrite")}
    return head, time.perf_counter(), run_metadata()


def end_results(doc: dict, out, t0: float, metadata: dict, overwrite: bool) -> None:
    """Stamp the metadata with the wall time since `t0`, write `doc` to `out`, say so."""
    doc["metadata"] = {**metadata, "wall_seconds": round(time.perf_counter() - t0, 1)}
    write_text(out, json.dumps(doc, indent=1) + "\n", overwrite=overwrite)
    print(f"wrote {out}")
