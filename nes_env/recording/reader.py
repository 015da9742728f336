"""Read recorded episodes back from an ``.rrd`` file, headless (``rerun.chunk.RrdReader``)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..integrate import final_window
from .writer import require_rerun

__all__ = ["list_recordings", "load_episode", "summarize"]


def _reader(path: str | Path):
    """A reader of the file with its recordings listed, or one clear error (a missing,
    empty, truncated or foreign file, a folder)."""
    require_rerun()
    from rerun.chunk import RrdReader

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such recording file")
    try:
        with warnings.catch_warnings():
            # a stream saved by a viewer (`rerun --save`) has no footer: rerun scans the
            # whole file instead, which is what this reader does anyway
            warnings.filterwarnings("ignore", message="RRD file has no footer")
            reader = RrdReader(str(path))
            reader.recordings()
    except Exception as err:  # rerun raises its own exception types for bad files
        raise ValueError(f"{path}: not a readable .rrd recording ({type(err).__name__}: "
                         f"{str(err).splitlines()[0][:160] if str(err) else ''})") from None
    return reader


def list_recordings(path: str | Path) -> list[str]:
    """Recording ids in the file, in the order they were written."""
    return [s.recording_id for s in _reader(path).recordings()]


def _unwrap(values: list):
    """One value per row from rerun's list-per-row columns."""
    out = [v[0] if isinstance(v, list) and len(v) == 1 else v for v in values]
    return out


def load_episode(path: str | Path, recording: str | int = 0) -> dict:
    """One recorded episode as numpy arrays.

    Returns ``{"recording_id", "name", "settings", "meta": {...}, "series": {entity:
    (steps, values)}, "geometry": {entity: (steps, array)}, "events": [(step, level,
    text)]}``; scalar series are keyed by the entity path's first part and the series'
    name (``"wing/theta"``); ``name`` is what the viewer lists the recording as, and
    ``settings`` the episode's settings document (Markdown; "" in older recordings).
    """
    reader = _reader(path)
    stores = reader.recordings()
    if not stores:
        raise ValueError(f"{path}: holds no recording")
    if isinstance(recording, int):
        if not 0 <= recording < len(stores):
            raise IndexError(f"recording = {recording} is invalid: valid 0..{len(stores) - 1}")
        store = stores[recording]
    else:
        matches = [s for s in stores if s.recording_id == recording]
        if not matches:
            raise KeyError(f"recording = {recording!r} is not in {path}")
        store = matches[0]
    out: dict = {"recording_id": store.recording_id, "name": "", "settings": "", "meta": {},
                 "series": {}, "geometry": {}, "events": []}
    parts: dict[str, list] = {}
    labels: dict[str, list[str]] = {}  # entity → its series names (static SeriesLines)
    scalars: list[tuple[str, np.ndarray, np.ndarray]] = []
    for chunk in reader.stream(store=store).to_chunks():
        entity = chunk.entity_path.lstrip("/")
        rb = chunk.to_record_batch()
        names = rb.schema.names
        if entity == "episode":
            out["meta"] = {n: _unwrap(rb.column(n).to_pylist())[0] for n in names
                           if not n.startswith("rerun.")}
            continue
        if entity == "__properties" and "RecordingInfo:name" in names:
            out["name"] = _unwrap(rb.column("RecordingInfo:name").to_pylist())[0]
            continue
        if entity == "episode/settings" and "TextDocument:text" in names:
            out["settings"] = _unwrap(rb.column("TextDocument:text").to_pylist())[0]
            continue
        if "SeriesLines:names" in names:
            labels[entity] = [str(v) for v in rb.column("SeriesLines:names").to_pylist()[0]]
        if "step" not in names:
            continue
        steps = np.asarray(rb.column("step").to_pylist(), dtype=np.int64)
        if "Scalars:scalars" in names:
            scalars.append((entity, steps, np.array(rb.column("Scalars:scalars").to_pylist(),
                                                    dtype=np.float64)))
        elif "LineStrips2D:strips" in names:
            vals = np.array([row[0] for row in rb.column("LineStrips2D:strips").to_pylist()])
            parts.setdefault(entity, []).append(("geometry", steps, vals))
        elif "Points2D:positions" in names:
            vals = np.array([row[0] for row in rb.column("Points2D:positions").to_pylist()])
            parts.setdefault(entity, []).append(("geometry", steps, vals))
        elif "TextLog:text" in names:
            texts = _unwrap(rb.column("TextLog:text").to_pylist())
            levels = _unwrap(rb.column("TextLog:level").to_pylist())
            out["events"] += list(zip(steps.tolist(), levels, texts, strict=True))
    for entity, steps, vals in scalars:
        parent = entity.split("/", 1)[0]
        names_k = labels.get(entity) or [str(k) for k in range(vals.shape[1])]
        for k, label in enumerate(names_k[:vals.shape[1]]):
            parts.setdefault(f"{parent}/{label}", []).append(("series", steps, vals[:, k]))
    for entity, chunks in parts.items():
        kind = chunks[0][0]
        steps = np.concatenate([c[1] for c in chunks])
        vals = np.concatenate([c[2] for c in chunks])
        order = np.argsort(steps, kind="stable")
        out[kind][entity] = (steps[order], vals[order])
    out["events"].sort(key=lambda e: e[0])
    return out


def summarize(path: str | Path) -> list[dict]:
    """Per episode recording (not the comparisons): episode, seed, speed, length, return,
    termination and RMS pitch and plunge over the final quarter of the recorded
    ``wing/theta`` and ``wing/h`` series (the window ``simulate`` and the evaluation
    measure in)."""
    rows = []
    for rid in list_recordings(path):
        ep = load_episode(path, rid)
        if rid.startswith("compare-") and not ep["meta"]:
            continue  # several policies side by side: their episodes are recorded too
        meta = ep["meta"]
        if "wing/theta" not in ep["series"] or "wing/h" not in ep["series"]:
            raise ValueError(f"{path}: recording {rid!r} is not an nes_env episode (no "
                             "wing/theta, wing/h series)")
        theta = final_window(ep["series"]["wing/theta"][1])
        h = final_window(ep["series"]["wing/h"][1])
        rows.append({
            "recording_id": rid, "episode": meta.get("episode"), "seed": meta.get("seed"),
            "speed": meta.get("speed"), "length": meta.get("length"),
            "return": meta.get("return"), "termination": meta.get("termination", ""),
            "rms_theta": float(np.sqrt(np.mean(theta**2))),
            "rms_h": float(np.sqrt(np.mean(h**2))),
        })
    return rows
