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
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..files import atomic_output, check_output
from ..tasks.step import INFO, INFO_BLOCKS
from .episode import EpisodeData

__all__ = [
    "APPLICATION_ID",
    "BLOCK_ENTITIES",
    "COMPARED",
    "COMPARE_APPLICATION_ID",
    "INFO_SERIES",
    "STATE_SERIES",
    "RrdRecorder",
    "Series",
    "blueprint",
    "comparison_blueprint",
    "comparison_panels",
    "episode_series",
    "panels",
    "recording_name",
    "require_rerun",
    "write_comparison",
    "write_episode",
]

APPLICATION_ID = "nes_env"
# Recordings that put several policies' episodes of one scenario side by side: an
# application of their own, so that the viewer gives them their own blueprint.
COMPARE_APPLICATION_ID = "nes_env_compare"
# Scalar series are written a few to an entity, one entity per block and unit (one panel
# of the viewer each: a quantity is never drawn on another's axis), named in the file
# (static SeriesLines names); the reader splits them back into "wing/theta",
# "reward/pitch", "device/actuator_work", ... by the entity's first part and the name.
STATE_SERIES = ("h", "theta", "y2", "h_dot", "theta_dot", "y2_dot")
STATE_UNITS = ("m", "rad", "m", "m/s", "rad/s", "m/s")
BLOCK_ENTITIES = {"reward": "reward", "device": "device", "energy": "energy",
                  "flight": "flight"}
# the entity (and panel) of each unit within a block, and the panel's title
UNIT_ENTITIES = {"m": "displacement", "rad": "pitch", "m/s": "velocity",
                 "rad/s": "pitch_rate", "N/m³": "stiffness", "N s/m": "damping",
                 "J/m": "energy", "W/m": "power", "-": "terms"}
# The key of each info value among the series load_episode returns ("reward/pitch", ...).
INFO_SERIES = {f.name: f"{BLOCK_ENTITIES[block]}/{f.series_label}"
               for block, span in INFO_BLOCKS.items() for f in INFO.fields[span]}
# the viewer's fonts have no combining dot: rates are written d/dt
_SYMBOLS = {"h": "h", "theta": "θ", "y2": "y2", "h_dot": "dh/dt", "theta_dot": "dθ/dt",
            "y2_dot": "dy2/dt", "nes_stiffness": "k_n2", "nes_damping": "C_y2",
            "energy_store": "store", "actuator_work": "actuator work (net)",
            "gust_velocity": "gust w_g", "speed": "U"}
_BLOCK_TITLES = {"wing": "wing", "reward": "reward", "device": "NES device",
                 "energy": "energy", "flight": "flight", "action": "action"}


@dataclass(frozen=True)
class Series:
    """Scalar series written to one entity and drawn in one panel: ``labels`` name its
    columns, ``values`` (n, m) one row per step, ``unit`` is theirs (one per panel)."""

    entity: str
    labels: tuple[str, ...]
    values: np.ndarray
    unit: str

    @property
    def title(self) -> str:
        """The panel's title: the block, the series and their unit."""
        block = _BLOCK_TITLES.get(self.entity.split("/")[0], self.entity.split("/")[0])
        names = ", ".join(_SYMBOLS.get(k, k.replace("_", " ")) for k in self.labels)
        return f"{block}: {names} [{self.unit}]" if self.unit != "-" else f"{block}: {names}"

    @property
    def shows_something(self) -> bool:
        """False for a panel of zeros only (a passive episode's actuator work, say)."""
        return bool(np.any(self.values != 0.0))


def _by_unit(prefix: str, labels, columns, units) -> list[Series]:
    """One Series per unit, in the order the units first appear."""
    out = []
    for unit in dict.fromkeys(units):
        keep = [k for k, u in enumerate(units) if u == unit]
        out.append(Series(f"{prefix}/{UNIT_ENTITIES.get(unit, 'values')}",
                          tuple(labels[k] for k in keep),
                          np.column_stack([columns[k] for k in keep]), unit))
    return out


def episode_series(ep: EpisodeData) -> list[Series]:
    """Every scalar series of the episode but the actions: the state, then each block of
    the step's info (the reward block gains its total and, in a panel of its own, the
    running return; the flight block the speed), one Series per block and unit."""
    states = [ep.states[:, k] for k in range(len(STATE_SERIES))]
    out = _by_unit("wing", STATE_SERIES, states, STATE_UNITS)
    n = len(ep.time)
    for block, span in INFO_BLOCKS.items():
        fields = [f for f in INFO.fields[span] if f.name in ep.info]
        labels = [f.series_label for f in fields]
        cols = [ep.info[f.name] for f in fields]
        units = [f.unit for f in fields]
        if block == "reward" and cols:
            labels.append("total")
            cols.append(ep.reward)
            units.append("-")
        if block == "flight":
            labels.insert(0, "speed")
            cols.insert(0, np.full(n, ep.speed))
            units.insert(0, "m/s")
        if cols:
            out += _by_unit(BLOCK_ENTITIES[block], labels, cols, units)
        if block == "reward" and fields:
            out.append(Series("reward/return", ("return",),
                              np.cumsum(ep.reward)[:, None], "-"))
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


def panels(ep: EpisodeData) -> dict[str, str]:
    """{entity: panel title} of the time-series panels that have something to show in this
    episode, in the blueprint's order."""
    out = {s.entity: s.title for s in episode_series(ep) if s.shows_something}
    if ep.actions is not None and len(ep.actions) > 0:
        out["action/values"] = "action (the policy's command, in [-1, 1])"
    return out


def blueprint(panel_titles: dict[str, str], *, collapse_panels: bool = True):
    """The section view beside one time-series panel per quantity (``panel_titles``:
    {entity: title}, e.g. the union of :func:`panels` over a file's episodes) in a grid;
    ``collapse_panels=False`` keeps the viewer's side panels (the list of recordings)."""
    import rerun.blueprint as rrb

    views = [rrb.TimeSeriesView(origin=f"/{entity}", name=title)
             for entity, title in panel_titles.items()]
    section = rrb.Vertical(rrb.Spatial2DView(origin="/section", name="section"),
                           rrb.TextDocumentView(origin="/episode/settings", name="episode"),
                           rrb.TextLogView(origin="/events", name="events"),
                           row_shares=[3, 2, 1])
    return rrb.Blueprint(rrb.Horizontal(section, rrb.Grid(*views, grid_columns=3),
                                        column_shares=[2, 5]),
                         collapse_panels=collapse_panels)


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
    series = [(s.entity, s.labels, s.values) for s in episode_series(ep)]
    series.append(("nes/placement", ("location", "mass_ratio"),
                   np.broadcast_to([ep.system.nes.location, ep.system.nes.mass_ratio],
                                   (n, 2))))
    # what the recording is: its name (the viewer's sources panel), its settings (a
    # document in the layout, and the recording's properties)
    rec.send_recording_name(recording_name(ep))
    rec.send_columns("episode/settings", indexes=[], columns=rr.TextDocument.columns(
        text=[settings_markdown(ep)], media_type=["text/markdown"]))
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
    events = [*ep.events, (n - 1, "INFO", outcome_text(ep))]
    ev_steps = np.array([s for s, _, _ in events])
    rec.send_columns("events", indexes=[
        rr.TimeColumn("step", sequence=ev_steps),
        rr.TimeColumn("time", duration=ep.time[np.minimum(ev_steps, n - 1)])],
        columns=rr.TextLog.columns(text=[t for _, _, t in events],
                                   level=[lv for _, lv, _ in events]))
    meta = {k: [v] for k, v in {**ep.meta, "length": ep.length,
                                 "return": ep.total_return}.items() if v is not None}
    rec.send_columns("episode", indexes=[], columns=rr.AnyValues.columns(**meta))


# What a comparison shows, one panel each: (entity, title, the episode's series or None)
COMPARED = (
    ("theta", "pitch θ [rad]", lambda ep: ep.states[:, 1]),
    ("h", "plunge h [m]", lambda ep: ep.states[:, 0]),
    ("k_n2", "NES stiffness k_n2 [N/m³]", lambda ep: ep.info.get("nes_stiffness")),
    ("C_y2", "NES damping C_y2 [N s/m]", lambda ep: ep.info.get("nes_damping")),
    ("store", "energy store [J/m]", lambda ep: ep.info.get("energy_store")),
    ("return", "return (running)", lambda ep: np.cumsum(ep.reward)
     if any(k.startswith("reward_") for k in ep.info) else None),
)


def _entity_name(policy: str) -> str:
    """A policy's name as one entity-path part (letters, digits, '-', '_', '.')."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in policy) or "policy"


def comparison_panels(episodes: dict[str, EpisodeData]) -> dict[str, str]:
    """{entity: title} of the comparison's panels that have something to show."""
    out = {}
    for entity, title, get in COMPARED:
        values = [get(ep) for ep in episodes.values()]
        if any(v is not None and np.any(np.asarray(v) != 0.0) for v in values):
            out[entity] = f"{title}: {' vs '.join(episodes)}"
    return out


def comparison_blueprint(panel_titles: dict[str, str], *, collapse_panels: bool = True):
    """One panel per compared quantity, every policy's series in it, beside the settings
    and the outcomes."""
    import rerun.blueprint as rrb

    views = [rrb.TimeSeriesView(origin=f"/{entity}", name=title)
             for entity, title in panel_titles.items()]
    side = rrb.Vertical(rrb.TextDocumentView(origin="/episode/settings", name="scenario"),
                        rrb.TextLogView(origin="/events", name="outcomes"), row_shares=[3, 2])
    return rrb.Blueprint(rrb.Horizontal(side, rrb.Grid(*views, grid_columns=2),
                                        column_shares=[2, 5]),
                         collapse_panels=collapse_panels)


def write_comparison(rec, title: str, episodes: dict[str, EpisodeData]) -> None:
    """Send the policies' episodes of one scenario as one recording: each compared
    quantity an entity, one child per policy (``theta/rl-ppo``, ...), so a panel shows
    them all on one axis; the settings of the first episode and every policy's outcome."""
    import rerun as rr

    rec.send_recording_name(title)
    first = next(iter(episodes.values()))
    # the scenario's settings (the first episode's, less what differs between policies)
    common = replace(first, meta={k: v for k, v in first.meta.items() if k not in
                                  ("policy", "episode", "termination", "truncated")})
    text = settings_markdown(common, title)
    rec.send_columns("episode/settings", indexes=[], columns=rr.TextDocument.columns(
        text=[text + "\npolicies: " + ", ".join(episodes) + " (the NES row: the first's)\n"],
        media_type=["text/markdown"]))
    steps_at_end, texts = [], []
    for policy, ep in episodes.items():
        part = _entity_name(policy)
        n = len(ep.time)
        for entity, _, get in COMPARED:
            values = get(ep)
            if values is None:
                continue
            rec.send_columns(f"{entity}/{part}", indexes=[], columns=rr.SeriesLines.columns(
                names=[policy]).partition([1]))
            _send_scalars(rec, f"{entity}/{part}", np.asarray(values)[:, None], np.arange(n),
                          ep.time)
        steps_at_end.append(n - 1)
        texts.append(f"{policy}: {outcome_text(ep)}")
    order = np.argsort(steps_at_end, kind="stable")
    ev_steps = np.array(steps_at_end)[order]
    times = [episodes[list(episodes)[k]].time[-1] for k in order]
    rec.send_columns("events", indexes=[
        rr.TimeColumn("step", sequence=ev_steps), rr.TimeColumn("time", duration=times)],
        columns=rr.TextLog.columns(text=[texts[k] for k in order],
                                   level=["INFO"] * len(order)))
    rec.flush()


def recording_name(ep: EpisodeData) -> str:
    """What the viewer lists the recording as: the policy, the scenario (or the episode and
    seed) and the speed."""
    m = ep.meta
    where = m.get("scenario") or ("" if m.get("command") else
                                  f"episode {m['episode']}" if "episode" in m else "")
    seed = f"seed {m['seed']}" if m.get("seed") is not None else ""
    parts = [m.get("policy") or m.get("command") or "", where, seed, f"U = {ep.speed:g} m/s"]
    return " · ".join(p for p in parts if p)


def settings_markdown(ep: EpisodeData, title: str | None = None) -> str:
    """The episode's settings as a Markdown table under ``title`` (default: the
    recording's name): flight, gust, wing, NES, the rest of its static values (device,
    seed, policy, ...)."""
    w, nes = ep.system.wing, ep.system.nes
    rows = [("speed U", f"{ep.speed:g} m/s")]
    m = dict(ep.meta)
    if m.get("flutter_speed"):
        rows.append(("flutter speed U_f (this NES)", f"{m.pop('flutter_speed'):.4g} m/s"))
    if "gust_amplitude" in m:
        rows.append(("gust (1-cosine) U_ds, H", f"{m.pop('gust_amplitude'):.4g} m/s, "
                                                f"{m.pop('gust_length', float('nan')):.4g} m"))
    rows += [("wing: m1, k_h0, k_θ0, k_θ1, k_θ2, c_s",
              f"{w.m1:g} kg, {w.k_h0:.4g} N/m, {w.k_theta0:.4g} N m/rad, "
              f"{w.k_theta1:.4g} N m/rad², {w.k_theta2:.4g} N m/rad³, {w.cs:g}"),
             ("NES: m2/m1, d, k_n2, C_y2" if nes.active else "NES",
              f"{nes.mass_ratio:g}, {nes.location:.4g} b, {nes.k_n2:.4g} N/m³, "
              f"{nes.C_y2:.4g} N s/m" if nes.active else "none")]
    for k in ("speed", "nes_mass_ratio", "nes_location"):
        m.pop(k, None)
    rows += [(k.replace("_", " "), f"{v:.6g}" if isinstance(v, float) else str(v))
             for k, v in m.items() if v is not None and v != ""]
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    return f"## {title or recording_name(ep)}\n\n| setting | value |\n| --- | --- |\n{table}\n"


def outcome_text(ep: EpisodeData) -> str:
    """The episode's end in one line: how it ended, its return (with a reward) and its
    pitch over the final quarter (the window every evaluation measures in)."""
    from ..integrate import final_window

    theta = final_window(ep.states[:, 1])
    ended = (ep.meta.get("termination") or
             ("truncated at the time limit" if ep.meta.get("truncated") else "ran to its end"))
    text = (f"end at t = {ep.time[-1]:.3f} s: {ended}; RMS θ {np.sqrt(np.mean(theta ** 2)):.4g}"
            f" rad, peak |θ| {np.max(np.abs(theta)):.4g} rad over the final quarter")
    if any(k.startswith("reward_") for k in ep.info):
        text += f"; return {ep.total_return:.4g}"
    return text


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
        self._panels: dict[str, str] = {}  # the union of the episodes' panels
        self._compare_panels: dict[str, str] = {}  # ... and of the comparisons' panels
        self._tmp = tempfile.TemporaryDirectory(prefix="nes_env_rrd_") if self.path else None
        self._closed = False
        self.recording_ids: list[str] = []

    def record(self, ep: EpisodeData) -> None:
        """One episode as one recording."""
        shown = panels(ep)
        rec = self._open(APPLICATION_ID, ep.recording_id, lambda: blueprint(shown))
        self._panels.update(shown)  # the file's blueprint shows what any episode shows
        write_episode(rec, ep)
        rec.disconnect()  # flushes
        self.recording_ids.append(ep.recording_id)

    def record_comparison(self, recording_id: str, title: str,
                          episodes: dict[str, EpisodeData]) -> None:
        """One recording of several policies' episodes of one scenario side by side
        (``episodes``: {policy name: its episode}), for the viewer's comparison layout."""
        shown = comparison_panels(episodes)
        rec = self._open(COMPARE_APPLICATION_ID, recording_id,
                         lambda: comparison_blueprint(shown))
        self._compare_panels.update(shown)
        write_comparison(rec, title, episodes)
        rec.disconnect()
        self.recording_ids.append(recording_id)

    def _open(self, application_id: str, recording_id: str, live_blueprint):
        """A stream for one recording: to a part of the file (its blueprint is written on
        close, from every recording's panels), or to the viewer with ``live_blueprint()``
        (made only then)."""
        import rerun as rr

        if self._closed:
            raise RuntimeError("the recorder is closed")
        rec = rr.RecordingStream(application_id, recording_id=recording_id,
                                 send_properties=False)
        if self.path is not None:
            part = Path(self._tmp.name) / f"{len(self._parts) + 1:06d}.rrd"
            rec.save(part)
            self._parts.append(part)
        elif self.connect is not None:
            rec.connect_grpc(self.connect, default_blueprint=live_blueprint())
        else:
            rec.spawn(default_blueprint=live_blueprint())
        return rec

    def close(self) -> Path | None:
        """Write the file (merging the episodes' recordings); returns its path."""
        if self._closed:
            return self.path
        self._closed = True
        if self.path is None or not self._parts:
            if self._tmp is not None:
                self._tmp.cleanup()
            return None
        # the blueprints, each in a part of its own, first; with several recordings the
        # viewer keeps its list of them (to pick one) open
        collapse = len(self._parts) == 1
        if self._compare_panels:
            layout = Path(self._tmp.name) / "compare.rbl"
            comparison_blueprint(self._compare_panels, collapse_panels=collapse).save(
                COMPARE_APPLICATION_ID, layout)
            self._parts.insert(0, layout)
        if self._panels:
            layout = Path(self._tmp.name) / "blueprint.rbl"
            blueprint(self._panels, collapse_panels=collapse).save(APPLICATION_ID, layout)
            self._parts.insert(0, layout)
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
                n_blueprints = sum(p.endswith(".rbl") for p in parts)
                if len(RrdReader(str(out)).recordings()) == len(parts) - n_blueprints:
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
