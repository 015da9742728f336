"""Write episodes as rerun recordings: columns with ``send_columns``, one file for all.

Each episode is one recording (``recording_id`` names the episode and seed) with two
timelines, ``step`` and ``time`` (simulated seconds), written in whole columns
(``rr.send_columns`` + ``rr.TimeColumn``), never one ``log`` call per step. A
:class:`RrdRecorder` given a path writes every episode into that one ``.rrd`` file
(recordings are written to parts and joined with ``rerun rrd route`` on ``close()``); with
``spawn=True`` or ``connect=URL`` it streams them to a live viewer instead.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..files import atomic_output, check_output
from ..tasks.step import INFO, INFO_BLOCKS
from .episode import EpisodeData

__all__ = ["APPLICATION_ID", "BLOCK_ENTITIES", "INFO_SERIES", "STATE_SERIES", "RrdRecorder",
           "default_blueprint", "info_series", "require_rerun", "write_episode"]

APPLICATION_ID = "nes_env"
# Scalar series are written a few to an entity (one column of vectors each: fewer, larger
# chunks), named in the file (static SeriesLines names); the reader splits them back into
# "wing/theta", "reward/pitch", "device/actuator_work", ... Each block of a step's info
# (nes_env.tasks.step.INFO_BLOCKS) is one entity.
STATE_SERIES = ("h", "theta", "y2", "h_dot", "theta_dot", "y2_dot")
BLOCK_ENTITIES = {"reward": "reward/terms", "device": "device/values",
                  "energy": "energy/terms", "flight": "flight/conditions"}
# The key of each info value among the series load_episode returns ("reward/pitch", ...).
INFO_SERIES = {f.name: f"{BLOCK_ENTITIES[block].split('/')[0]}/{f.series_label}"
               for block, span in INFO_BLOCKS.items() for f in INFO.fields[span]}


def info_series(ep: EpisodeData) -> list[tuple[str, list[str], np.ndarray]]:
    """(entity, series labels, values (n, m)) of the episode's info values, block by block:
    the reward block gains its total and the running return, the flight block the speed."""
    out = []
    n = len(ep.time)
    for block, span in INFO_BLOCKS.items():
        fields = [f for f in INFO.fields[span] if f.name in ep.info]
        labels = [f.series_label for f in fields]
        cols = [ep.info[f.name] for f in fields]
        if block == "reward" and cols:
            labels += ["total", "return"]
            cols += [ep.reward, np.cumsum(ep.reward)]
        if block == "flight":
            labels.insert(0, "speed")
            cols.insert(0, np.full(n, ep.speed))
        if cols:
            out.append((BLOCK_ENTITIES[block], labels, np.column_stack(cols)))
    return out


def require_rerun():
    """Import rerun, or say which extra to install."""
    try:
        import rerun as rr
    except ImportError as err:
        from gymnasium.error import DependencyNotInstalled

        raise DependencyNotInstalled(
            'rerun-sdk is not installed: pip install "nes-env[logging]"') from err
    return rr


@lru_cache(maxsize=1)
def default_blueprint():
    """The section view beside stacked time-series views."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial2DView(origin="/section", name="section"),
        rrb.Vertical(
            rrb.TimeSeriesView(origin="/wing", name="wing (h m, θ rad, y2 m)"),
            rrb.TimeSeriesView(origin="/device", name="NES device (settings, work, store)"),
            rrb.TimeSeriesView(origin="/reward", name="reward"),
            rrb.TimeSeriesView(origin="/energy", name="energy and flows"),
        ),
        column_shares=[2, 3]))


# Rows sent per chunk: a recording streams to its file in pieces of this many steps, so the
# memory it takes is bounded whatever the episode's length (2e6 steps in one piece took ten
# times the simulation's own memory).
CHUNK_ROWS = 50_000


def write_episode(rec, ep: EpisodeData, chunk_rows: int | None = None) -> None:
    """Send one episode's columns to the recording stream ``rec``, ``chunk_rows`` steps at a
    time (each piece flushed to the sink before the next is made).

    Everything goes through ``send_columns`` (static values with no index), so chunks reach
    the file in the order they were made, which ``rrd route`` relies on."""
    import rerun as rr

    chunk_rows = chunk_rows or CHUNK_ROWS
    n = len(ep.time)
    series = [("wing/state", STATE_SERIES, ep.states),
              ("nes/placement", ("location", "mass_ratio"),
               np.broadcast_to([ep.system.nes.location, ep.system.nes.mass_ratio], (n, 2))),
              *info_series(ep)]
    for entity, names, values in series:  # the series' names, once
        rec.send_columns(entity, indexes=[], columns=rr.SeriesLines.columns(
            names=list(names)).partition([np.shape(values)[1]]))
    has_actions = ep.actions is not None and len(ep.actions) > 0
    if has_actions:
        rec.send_columns("action/values", indexes=[], columns=rr.SeriesLines.columns(
            names=[str(k) for k in range(ep.actions.shape[1])]).partition(
            [ep.actions.shape[1]]))
    for lo in range(0, n, chunk_rows):
        rows = slice(lo, min(n, lo + chunk_rows))
        _send_rows(rec, ep, rows, series)
        if has_actions:  # action k is taken at step k + 1
            a_rows = slice(max(0, rows.start - 1) if lo else 0, rows.stop - 1)
            steps = np.arange(a_rows.start, a_rows.stop) + 1
            if len(steps):
                _send_scalars(rec, "action/values", ep.actions[a_rows], steps, ep.time[steps])
        rec.flush()
    if ep.events:
        ev_steps = np.array([s for s, _, _ in ep.events])
        rec.send_columns("events", indexes=[
            rr.TimeColumn("step", sequence=ev_steps),
            rr.TimeColumn("time", duration=ep.time[np.minimum(ev_steps, n - 1)])],
            columns=rr.TextLog.columns(text=[t for _, _, t in ep.events],
                                       level=[lv for _, lv, _ in ep.events]))
    meta = {k: [v] for k, v in {**ep.meta, "length": ep.length,
                                 "return": ep.total_return}.items() if v is not None}
    rec.send_columns("episode", indexes=[], columns=rr.AnyValues.columns(**meta))


def _send_scalars(rec, entity: str, values, steps: np.ndarray, times: np.ndarray) -> None:
    import rerun as rr

    values = np.ascontiguousarray(values, dtype=np.float64).reshape(len(steps), -1)
    rows, m = values.shape
    rec.send_columns(entity, indexes=[rr.TimeColumn("step", sequence=steps),
                                      rr.TimeColumn("time", duration=times)],
                     columns=rr.Scalars.columns(scalars=values.ravel()).partition(
                         np.full(rows, m)))


def _send_rows(rec, ep: EpisodeData, rows: slice, series) -> None:
    """Steps ``rows`` of every series and of the section's geometry."""
    import rerun as rr

    from ..geometry import section_geometry

    steps = np.arange(rows.start, rows.stop)
    times = ep.time[rows]
    for entity, _, values in series:
        _send_scalars(rec, entity, values[rows], steps, times)
    idx = [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("time", duration=times)]
    g = section_geometry(ep.system, ep.states[rows])
    one_each = np.ones(len(steps), dtype=np.int64)  # one strip per row
    rec.send_columns("section/outline", indexes=idx, columns=rr.LineStrips2D.columns(
        strips=g.outline.astype(np.float32)).partition(one_each))
    rec.send_columns("section/elastic_axis", indexes=idx,
                     columns=rr.Points2D.columns(positions=g.elastic_axis))
    if ep.system.nes.active:
        rec.send_columns("section/nes", indexes=idx,
                         columns=rr.Points2D.columns(positions=g.nes_mass))
        spring = np.stack([g.nes_anchor, g.nes_mass], axis=1).astype(np.float32)
        rec.send_columns("section/nes_spring", indexes=idx, columns=rr.LineStrips2D.columns(
            strips=spring).partition(one_each))


def _rerun_cli() -> list[str]:
    """The rerun command-line binary shipped with rerun-sdk (no interpreter start-up)."""
    if "RERUN_CLI_PATH" in os.environ:
        return [os.environ["RERUN_CLI_PATH"]]
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).with_name("rerun.exe" if os.name == "nt" else "rerun")
        if exe.exists():
            return [str(exe)]
    except ImportError:
        pass
    return [sys.executable, "-m", "rerun"]


class RrdRecorder:
    """Collects episodes into one ``.rrd`` file (``path``) or streams them to a viewer.

    The file is written when the recorder is closed (or leaves its ``with`` block); an
    existing file is only replaced with ``overwrite=True``.
    """

    def __init__(self, path: str | Path | None = None, *, spawn: bool = False,
                 connect: str | None = None, overwrite: bool = False):
        require_rerun()
        if path is None and not spawn and connect is None:
            raise ValueError("RrdRecorder needs a path, spawn=True or connect=URL")
        self.path = None if path is None else check_output(path, overwrite=overwrite,
                                                            suffix=".rrd", name="path")
        self.overwrite = overwrite
        self.spawn, self.connect = spawn, connect
        self._parts: list[Path] = []
        self._tmp = tempfile.TemporaryDirectory(prefix="nes_env_rrd_") if self.path else None
        self._closed = False
        self.recording_ids: list[str] = []

    def record(self, ep: EpisodeData) -> None:
        import rerun as rr

        if self._closed:
            raise RuntimeError("the recorder is closed")
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=ep.recording_id,
                                 send_properties=False)
        if self.path is not None:
            if not self._parts:  # the file needs the blueprint once, in a part of its own
                blueprint = Path(self._tmp.name) / "blueprint.rbl"
                default_blueprint().save(APPLICATION_ID, blueprint)
                self._parts.append(blueprint)
            part = Path(self._tmp.name) / f"{len(self._parts):06d}.rrd"
            rec.save(part)
            self._parts.append(part)
        elif self.connect is not None:
            rec.connect_grpc(self.connect, default_blueprint=default_blueprint())
        else:
            rec.spawn(default_blueprint=default_blueprint())
        write_episode(rec, ep)
        rec.disconnect()  # flushes
        self.recording_ids.append(ep.recording_id)

    def close(self) -> Path | None:
        """Write the file (merging the episodes' recordings); returns its path."""
        if self._closed:
            return self.path
        self._closed = True
        if self.path is None or len(self._parts) < 2:
            if self._tmp is not None:
                self._tmp.cleanup()
            return None
        try:
            # joined next to the target, then moved into place whole; without overwrite a
            # file that appeared at the path meanwhile is kept (OutputError)
            with atomic_output(self.path, overwrite=self.overwrite, name="path") as out:
                self._join(out)
        finally:
            self._tmp.cleanup()
        return self.path

    def _join(self, out: Path) -> None:
        """One file of all parts: `rrd route` concatenates them without decoding (fast);
        where it fails (it can panic on some chunk orders) `rrd merge` re-encodes them."""
        parts = list(map(str, self._parts))
        proc = subprocess.run([*_rerun_cli(), "rrd", "route", *parts, "-o", str(out)],
                              capture_output=True, text=True)
        if proc.returncode == 0:
            from rerun.chunk import RrdReader

            try:
                if len(RrdReader(str(out)).recordings()) == len(parts) - 1:  # − blueprint
                    return
            except Exception:  # an unreadable result: merge instead
                pass
        proc = subprocess.run([*_rerun_cli(), "rrd", "merge", *parts, "-o", str(out)],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"rerun rrd merge failed: {proc.stderr[-2000:]}")

    def __enter__(self) -> RrdRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
