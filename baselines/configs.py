"""Named baselines: passive NES configurations, and saved ones with their provenance.

- ``no-nes``: the bare 2-DOF wing.
- ``paper-{3,5}pct-{front,center,back}``: the paper's NES (Sects. 5.1–5.2, Table 2):
  m2 = 3 or 5 % of m1 at d = −0.3 b, 0 or +0.3 b, k_n2 = 1.5e5 N/m³, C_y2 = 0.5 N s/m.
- ``tmd-5pct``: a linear tuned-mass damper of the same 5 % mass, tuned to the flutter
  frequency ω_f of the wing by Den Hartog's rules (frequency ratio 1/(1 + μ), damping ratio
  √(3μ / (8 (1 + μ)³))), at the chord point that moves most in the flutter mode.
- ``optimized-passive`` (and ``optimized-passive-mass``): the best fixed NES found by the
  global search of :mod:`baselines.search`, shipped as JSON files in ``baselines/configs/``
  with their provenance (suite, seed, budget, objective).
- ``groundhook`` and ``switched-stiffness``: the classical semi-active laws of
  :mod:`baselines.semi_active`, their gains tuned on the train suite by the same search,
  shipped the same way (with the env id and placement they act in).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path

import numpy as np

from nes_env.analysis.flutter import flutter_speed, state_matrix
from nes_env.params import NES_TABLE2, NO_NES, NESParams, ParameterError, System, wing_preset

__all__ = [
    "CONFIG_DIR",
    "PASSIVE_CONFIGS",
    "all_config_names",
    "env_keywords",
    "load_config",
    "named_config",
    "passive_config",
    "placement_kwargs",
    "save_config",
    "tuned_mass_damper",
]

CONFIG_DIR = Path(__file__).with_name("configs")
_LOCATIONS = {"front": -0.3, "center": 0.0, "back": 0.3}

PASSIVE_CONFIGS: dict[str, NESParams] = {"no-nes": NO_NES}
for _pct in (3, 5):
    for _where, _d in _LOCATIONS.items():
        PASSIVE_CONFIGS[f"paper-{_pct}pct-{_where}"] = NESParams(
            mass_ratio=_pct / 100.0, location=_d, k_n2=NES_TABLE2.k_n2, C_y2=NES_TABLE2.C_y2)


@lru_cache(maxsize=16)
def tuned_mass_damper(mass_ratio: float = 0.05, wing: str = "subcritical") -> NESParams:
    """Den Hartog's linear absorber of ``mass_ratio`` tuned to the wing's flutter mode."""
    system = System(wing_preset(wing), NO_NES)
    fl = flutter_speed(system)
    lam, vecs = np.linalg.eig(state_matrix(system, fl.speed))
    mode = vecs[:, int(np.argmin(np.abs(lam - fl.eigenvalue)))]
    lo, hi = system.wing.nes_location_range
    ends = np.array([lo, hi]) * system.wing.b
    motion = np.abs(mode[0] + ends * mode[1])  # vertical displacement h + ξ θ at each end
    location = (lo, hi)[int(np.argmax(motion))]
    mu = mass_ratio
    omega = fl.frequency / (1.0 + mu)
    zeta = np.sqrt(3.0 * mu / (8.0 * (1.0 + mu) ** 3))
    m2 = mu * system.wing.m1
    return NESParams(mass_ratio=mu, location=float(location), k_n2=0.0,
                     C_y2=float(2.0 * zeta * m2 * omega), k_n0=float(m2 * omega**2))


def save_config(path: str | Path, name: str, nes: NESParams, provenance: dict, *,
                overwrite: bool = False) -> Path:
    """Write a named NES configuration and its provenance as JSON (never silently replaced)."""
    return save_document(path, {"name": name, "nes": asdict(nes), "provenance": provenance},
                         overwrite=overwrite)


def save_document(path: str | Path, doc: dict, *, overwrite: bool = False) -> Path:
    """Write a configuration document as JSON, atomically; an existing file only with
    ``overwrite``."""
    from nes_env.files import write_text

    return write_text(path, json.dumps(doc, indent=2) + "\n", overwrite=overwrite)


def load_config(path: str | Path) -> dict:
    """A saved configuration: a passive NES ``{"kind": "passive", "name", "nes": NESParams,
    "provenance"}`` or a semi-active law ``{"kind": "law", "name", "law", "gains",
    "env_id", "env_kwargs", "provenance"}``."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
        if not isinstance(doc, dict):
            raise TypeError("the top level is not an object")
        if "law" in doc:
            from .semi_active import LAWS

            if doc["law"] not in LAWS or not isinstance(doc["gains"], dict):
                raise KeyError("law")
            return {"kind": "law", "name": str(doc["name"]), "law": doc["law"],
                    "gains": {k: float(v) for k, v in doc["gains"].items()},
                    "env_id": str(doc["env_id"]), "env_kwargs": dict(doc["env_kwargs"]),
                    "provenance": dict(doc["provenance"])}
        nes = NESParams(**doc["nes"])
        return {"kind": "passive", "name": str(doc["name"]), "nes": nes,
                "provenance": dict(doc["provenance"])}
    except FileNotFoundError:
        raise ParameterError("policy", str(path), "an existing configuration file") from None
    except IsADirectoryError:
        raise ParameterError("policy", str(path), "a configuration file, not a folder") from None
    except UnicodeDecodeError:  # a binary file: say so, not its bytes
        raise ValueError(f"{path}: not a configuration file (not UTF-8 text)") from None
    except (KeyError, TypeError, ValueError) as err:
        what = " ".join(f"{type(err).__name__}: {err}".split())
        raise ValueError(f"{path}: not a configuration file ({what[:160]})") from None


def _saved_configs() -> dict[str, Path]:
    return {p.stem: p for p in sorted(CONFIG_DIR.glob("*.json"))}


def all_config_names() -> list[str]:
    """Every named baseline: the built-in passive NES and the shipped saved ones (passive
    NES and semi-active laws)."""
    return [*PASSIVE_CONFIGS, "tmd-5pct", *_saved_configs()]


def named_config(name: str) -> dict:
    """A named baseline as :func:`load_config` returns it."""
    if name in PASSIVE_CONFIGS:
        return {"kind": "passive", "name": name, "nes": PASSIVE_CONFIGS[name], "provenance": {}}
    if name == "tmd-5pct":
        return {"kind": "passive", "name": name, "nes": tuned_mass_damper(0.05),
                "provenance": {"method": "Den Hartog's rules at the flutter frequency"}}
    saved = _saved_configs()
    if name in saved:
        return load_config(saved[name])
    raise ParameterError("policy", name, "one of " + ", ".join(all_config_names())
                         + ", a configuration .json, a run folder or a model .zip")


def passive_config(name: str) -> NESParams:
    """The NES of a named passive configuration."""
    cfg = named_config(name)
    if cfg["kind"] != "passive":
        raise ParameterError("policy", name, "a passive NES configuration (this is a "
                             f"{cfg['kind']})")
    return cfg["nes"]


def placement_kwargs(name: str) -> dict[str, float]:
    """The env keywords that put a named cubic NES on the wing: its mass ratio and location,
    and its stiffness and damping as the initial settings (``nes_mass_ratio``, ...)."""
    nes = passive_config(name)
    if nes.k_n0 != 0.0 or nes.k_n2 == 0.0 or nes.mass_ratio == 0.0:
        raise ParameterError("nes_from", name, "a cubic NES configuration (not a TMD)")
    return {"nes_mass_ratio": nes.mass_ratio, "nes_location": nes.location,
            "nes_stiffness": nes.k_n2, "nes_damping": nes.C_y2}


# Env keywords that are pairs: JSON and YAML give lists, the env wants tuples.
_PAIRS = ("speed_range", "gust_amplitude_range", "gust_length_range", "stiffness_range",
          "damping_range", "mass_ratio_range", "location_range", "tunable")


def env_keywords(raw: dict) -> dict:
    """Env keywords as a run or hyperparameter file writes them: lists as tuples, and
    ``nes_from: <name>`` (runs written before the placement was spelled out) expanded into
    that configuration's placement (:func:`placement_kwargs`)."""
    if not isinstance(raw, dict):
        raise ParameterError("env_kwargs", raw, "a mapping of env keywords")
    kwargs = dict(raw)
    name = kwargs.pop("nes_from", None)
    if name is not None:
        try:
            kwargs = {**placement_kwargs(name), **kwargs}
        except ParameterError as err:
            raise ParameterError("nes_from", name, "a cubic passive NES configuration: "
                                 + ", ".join(n for n in all_config_names()
                                             if n not in ("no-nes", "tmd-5pct")
                                             and named_config(n)["kind"] == "passive")) \
                from err
    for key in _PAIRS:
        if isinstance(kwargs.get(key), list):
            kwargs[key] = tuple(kwargs[key])
    if isinstance(kwargs.get("gust_schedule"), list):
        kwargs["gust_schedule"] = tuple(tuple(g) for g in kwargs["gust_schedule"])
    return kwargs
