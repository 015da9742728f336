"""Versioned scenario suites: the fixed, seeded episodes every policy is evaluated on.

A suite file (JSON) holds ``{"version": int, "suites": {name: [scenario, ...]}}``; each
scenario fixes the wing preset, c_s, flight speed [m/s], 1-cosine gust peak [m/s] and
gradient [m], turbulence (null, or a model, σ_w and L), duration [s] and seed, and
optionally (0 when absent) the spread of the wing drawn from the seed and the sensors'
noise. The package ships ``nes_env/evaluation/suites/v3.json`` (the default, written by
``scripts/make_suites.py``: ``train`` and ``test``, the ``stress`` suite, and ``test-large``,
the test suite's conditions drawn 144 times), ``v2.json`` (the same without test-large) and
``v1.json`` (``train`` and ``test``, as first released). A suite keeps its scenarios bit for
bit from one file version to the next.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

from nes_env.params import WING_PRESETS
from nes_env.tasks.config import OUT_OF_LAB

__all__ = ["DEFAULT_SUITE_FILE", "Scenario", "SuiteError", "load_suite"]

DEFAULT_SUITE_FILE = Path(__file__).with_name("suites") / "v3.json"


class SuiteError(ValueError):
    """A suite file that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class Scenario:
    name: str
    wing: str
    cs: float
    speed: float           # [m/s]
    gust_amplitude: float  # 1-cosine peak U_ds [m/s]
    gust_length: float     # gradient H [m]
    duration: float        # [s]
    seed: int
    turbulence: dict | None = None
    wing_uncertainty: float = 0.0  # relative spread of the wing drawn from the seed
    sensor_noise: float = 0.0      # on an active policy's measured observations

    def env_kwargs(self) -> dict:
        """Env keyword arguments this scenario fixes: wing, c_s, its turbulence, and (when
        not zero) the spread of its wing and the noise of the sensors."""
        kw = {"wing": self.wing, "cs": self.cs}
        if self.turbulence is not None:
            kw.update(turbulence=self.turbulence["model"],
                      turbulence_intensity=float(self.turbulence["intensity"]),
                      turbulence_scale=float(self.turbulence["scale"]))
        for name in OUT_OF_LAB:
            if getattr(self, name):
                kw[name] = getattr(self, name)
        return kw

    def options(self) -> dict[str, float]:
        """The env ``reset`` options that reproduce this scenario's flight condition."""
        return {"speed": self.speed, "gust_amplitude": self.gust_amplitude,
                "gust_length": self.gust_length}

    def as_dict(self) -> dict:
        return asdict(self)


def _field(where: str, raw: dict, key: str, kind, check=None, valid: str = ""):
    if key not in raw:
        raise SuiteError(f"{where}: missing field '{key}'")
    value = raw[key]
    ok = isinstance(value, kind) and not isinstance(value, bool)
    if ok and isinstance(value, float | int) and not isinstance(value, bool):
        ok = math.isfinite(value)
    if not ok or (check is not None and not check(value)):
        raise SuiteError(f"{where}: field '{key}' = {value!r} is invalid: valid {valid}")
    return value


def _scenario(where: str, raw: dict) -> Scenario:
    if not isinstance(raw, dict):
        raise SuiteError(f"{where}: a scenario must be an object, got {raw!r}")
    known = {"name", "wing", "cs", "speed", "gust_amplitude", "gust_length", "duration", "seed",
             "turbulence", *OUT_OF_LAB}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise SuiteError(f"{where}: unknown field '{unknown[0]}' "
                         f"(valid: {', '.join(sorted(known))})")
    name = _field(where, raw, "name", str, valid="a string")
    where = f"{where} ({name})"
    turbulence = raw.get("turbulence")
    if turbulence is not None:
        valid = ("null or {\"model\": \"dryden\"|\"von_karman\", \"intensity\": σ_w ≥ 0 m/s, "
                 "\"scale\": L > 0 m}")
        ok = (isinstance(turbulence, dict) and set(turbulence) == {"model", "intensity", "scale"}
              and turbulence["model"] in ("dryden", "von_karman")
              and all(isinstance(turbulence[k], int | float) and math.isfinite(turbulence[k])
                      for k in ("intensity", "scale"))
              and turbulence["intensity"] >= 0 and turbulence["scale"] > 0)
        if not ok:
            raise SuiteError(f"{where}: field 'turbulence' = {turbulence!r} is invalid: "
                             f"valid {valid}")
    return Scenario(
        name=name,
        wing=_field(where, raw, "wing", str, lambda v: v in WING_PRESETS,
                    "one of " + ", ".join(WING_PRESETS)),
        cs=float(_field(where, raw, "cs", int | float, valid="a finite number")),
        speed=float(_field(where, raw, "speed", int | float, lambda v: v > 0, "> 0 m/s")),
        gust_amplitude=float(_field(where, raw, "gust_amplitude", int | float,
                                    valid="a finite number (m/s)")),
        gust_length=float(_field(where, raw, "gust_length", int | float, lambda v: v > 0,
                                 "> 0 m")),
        duration=float(_field(where, raw, "duration", int | float, lambda v: 0 < v <= 600,
                              "in (0, 600] s")),
        seed=int(_field(where, raw, "seed", int, lambda v: v >= 0, "a non-negative integer")),
        turbulence=dict(turbulence) if turbulence is not None else None,
        **{name: _out_of_lab(where, raw, name) for name in OUT_OF_LAB},
    )


def _out_of_lab(where: str, raw: dict, name: str) -> float:
    """An optional out-of-the-lab field: 0 when absent, else within its env keyword's range."""
    if name not in raw:
        return 0.0
    valid = OUT_OF_LAB[name]
    try:
        return valid.check(name, raw[name])
    except ValueError:
        raise SuiteError(f"{where}: field '{name}' = {raw[name]!r} is invalid: valid "
                         f"[{valid.low:g}, {valid.high:g}]") from None


def load_suite(name: str, path: str | Path | None = None) -> tuple[list[Scenario], int]:
    """The scenarios of suite ``name`` in the file (default: the shipped v3) and its version."""
    path = Path(path) if path is not None else DEFAULT_SUITE_FILE
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise SuiteError(f"{path}: no such suite file") from None
    except IsADirectoryError:
        raise SuiteError(f"{path}: a folder, not a suite file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise SuiteError(f"{path}: not valid JSON ({err})") from None
    except OSError as err:
        raise SuiteError(f"{path}: cannot be read ({err.strerror})") from None
    if not isinstance(doc, dict):
        raise SuiteError(f"{path}: the top level must be an object")
    version = _field(str(path), doc, "version", int, lambda v: v >= 1, "an integer ≥ 1")
    suites = _field(str(path), doc, "suites", dict, valid="an object of suites")
    if name not in suites:
        raise SuiteError(f"{path}: no suite '{name}' (valid: {', '.join(sorted(suites))})")
    raw = suites[name]
    if not isinstance(raw, list) or not raw:
        raise SuiteError(f"{path}: suite '{name}' must be a non-empty list of scenarios")
    scenarios = [_scenario(f"{path}: suites.{name}[{i}]", s) for i, s in enumerate(raw)]
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise SuiteError(f"{path}: suite '{name}' has duplicate scenario names")
    return scenarios, version
