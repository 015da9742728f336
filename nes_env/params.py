"""Parameters of the airfoil–NES system, in SI units, validated at construction.

Symbols follow Bichiou, Hajj & Nayfeh (2016). Every dataclass checks its values in
``__post_init__`` and raises :class:`ParameterError` (a ``ValueError``) that names the
parameter, its value and the valid range, so bad input fails where it is given, never
deep inside a compiled kernel.

The presets reproduce the paper: ``table1`` (linear wing of Table 1), ``subcritical``
(Sect. 5.3) and ``supercritical`` (Sect. 5.4), and the NES of Table 2.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from functools import lru_cache

import numpy as np

__all__ = [
    "NES_KEYWORDS",
    "NES_TABLE2",
    "NO_NES",
    "WING_PRESETS",
    "DivergenceBounds",
    "NESParams",
    "ParameterError",
    "System",
    "WingParams",
    "check_count",
    "check_value",
    "interval_text",
    "wing_preset",
]


class ParameterError(ValueError):
    """A parameter outside its valid range; ``name`` is the parameter's field name."""

    def __init__(self, name: str, value: object, valid: str, unit: str = ""):
        self.name = name
        self.value = value
        self.valid = valid
        unit = f" {unit}" if unit else ""
        super().__init__(f"{name} = {value!r}{unit} is invalid: valid range {valid}")


def interval_text(low: float = -math.inf, high: float = math.inf, low_open: bool = False,
                  high_open: bool = False) -> str:
    """The interval as an error message writes it: ``[0, 1]``, ``(0, ∞)``."""
    lo = "(" if low_open or math.isinf(low) else "["
    hi = ")" if high_open or math.isinf(high) else "]"
    return f"{lo}{low:g}, {high:g}{hi}".replace("inf", "∞")


def check_value(name: str, value: object, *, low: float = -math.inf, high: float = math.inf,
                low_open: bool = False, high_open: bool = False, unit: str = "") -> float:
    """``value`` as a float, or ParameterError unless it is a finite real number (not a
    string or a bool) in the given interval."""
    if isinstance(value, str | bytes | bool | np.bool_) or not isinstance(
            value, int | float | np.integer | np.floating):
        raise ParameterError(name, value, "a real number " + interval_text(
            low, high, low_open, high_open), unit)
    x = float(value)
    if not (low < x < high or (x == low and not low_open) or (x == high and not high_open)):
        valid = interval_text(low, high, low_open, high_open)
        raise ParameterError(name, value, ("finite " if not math.isfinite(x) else "") + valid,
                             unit)
    if not math.isfinite(x):  # an infinite bound admits it: still refused
        raise ParameterError(name, value, "finite " + interval_text(low, high, low_open,
                                                                    high_open), unit)
    return x


def check_count(name: str, value: object, low: int = 1, high: float = 10**12) -> int:
    """``value`` as an int, or ParameterError unless it is an integer (not a bool or a
    float) in [low, high]."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer) \
            or not low <= value <= high:
        raise ParameterError(name, value, f"an integer in [{low:g}, {high:g}]")
    return int(value)


@dataclass(frozen=True)
class WingParams:
    """Rigid pitch–plunge section on polynomial springs with quasi-steady aerodynamics.

    Restoring force and moment: ``k_h0 h + k_h1 h² + k_h2 h³`` and
    ``k_theta0 θ + k_theta1 θ² + k_theta2 θ³``. Aerodynamics (Eq. 13):
    ``L = ρ U² b C_lα (α_eff − c_s α_eff³)``, ``M = ρ U² b² (½ + a) C_lα (α_eff − c_s α_eff³)``.
    """

    m1: float = 2.049            # wing mass [kg]
    b: float = 0.135             # semichord [m]
    I_e: float = 0.0558          # pitch inertia about the elastic axis [kg m²]
    a: float = -0.6847           # elastic-axis position from mid-chord [semichords]
    e: float = 0.0447            # elastic axis → centre of gravity, aft [m] (x_θ, Table 1)
    k_h0: float = 2844.4         # linear plunge stiffness [N/m]
    k_h1: float = 0.0            # quadratic plunge stiffness [N/m²]
    k_h2: float = 0.0            # cubic plunge stiffness [N/m³]
    k_theta0: float = 6.833      # linear pitch stiffness [N m/rad]
    k_theta1: float = 0.0        # quadratic pitch stiffness [N m/rad²]
    k_theta2: float = 0.0        # cubic pitch stiffness [N m/rad³]
    C_h: float = 27.43           # plunge damping [N s/m]
    C_theta: float = 0.036       # pitch damping [N m s/rad]
    rho: float = 1.225           # air density [kg/m³]; 0 switches aerodynamics off
    cs: float = 0.0              # cubic aerodynamic coefficient c_s [1/rad²]
    cl_alpha: float = 2.0 * math.pi  # lift-curve slope C_lα [1/rad]

    def __post_init__(self) -> None:
        check_value("m1", self.m1, low=0.0, low_open=True, unit="kg")
        check_value("b", self.b, low=0.0, low_open=True, unit="m")
        check_value("I_e", self.I_e, low=0.0, low_open=True, unit="kg m²")
        check_value("a", self.a, low=-1.0, high=1.0, unit="semichords")
        check_value("e", self.e, unit="m")
        check_value("k_h0", self.k_h0, low=0.0, low_open=True, unit="N/m")
        check_value("k_theta0", self.k_theta0, low=0.0, low_open=True, unit="N m/rad")
        for name in ("k_h1", "k_h2", "k_theta1", "k_theta2", "cs", "cl_alpha"):
            check_value(name, getattr(self, name))
        check_value("C_h", self.C_h, low=0.0, unit="N s/m")
        check_value("C_theta", self.C_theta, low=0.0, unit="N m s/rad")
        check_value("rho", self.rho, low=0.0, unit="kg/m³")
        if self.I_e <= self.m1 * self.e**2:
            # I_cg = I_e − m1 e² must be positive, or the mass matrix is not positive definite.
            raise ParameterError("I_e", self.I_e, f"({self.m1 * self.e**2:g}, ∞) (> m1 e²)",
                                 "kg m²")

    @property
    def I_cg(self) -> float:
        """Pitch inertia about the centre of gravity [kg m²]."""
        return self.I_e - self.m1 * self.e**2

    @property
    def cm_alpha(self) -> float:
        """Moment-curve slope about the elastic axis, C_mα = (½ + a) C_lα [1/rad]."""
        return (0.5 + self.a) * self.cl_alpha

    @property
    def nes_location_range(self) -> tuple[float, float]:
        """Chord extent measured from the elastic axis [semichords]: (leading, trailing edge)."""
        return (-1.0 - self.a, 1.0 - self.a)


WING_PRESETS: dict[str, WingParams] = {
    "table1": WingParams(),
    "subcritical": WingParams(k_theta1=9.967, k_theta2=67.685),
    "supercritical": WingParams(k_theta1=90.0),
}


def wing_preset(name: str, **overrides: float) -> WingParams:
    """A named wing of the paper, with any field overridden (validated again)."""
    if name not in WING_PRESETS:
        raise ParameterError("wing", name, "one of " + ", ".join(WING_PRESETS))
    return replace(WING_PRESETS[name], **overrides)


@dataclass(frozen=True)
class NESParams:
    """Nonlinear energy sink: a mass on a cubic (optionally also linear) spring and a damper.

    The NES mass ``m2 = mass_ratio · m1`` sits at ``d = location · b`` from the elastic axis
    (positive aft) and moves vertically by ``y2`` relative to the wing. Restoring force
    ``k_n0 y2 + k_n2 y2³``; with ``k_n2 = 0`` and ``k_n0 > 0`` it is a linear tuned-mass
    damper. ``mass_ratio = 0`` removes the NES (2-DOF wing).
    """

    mass_ratio: float = 0.05     # m2 / m1 [-]
    location: float = -0.3       # d / b, from the elastic axis, positive aft [semichords]
    k_n2: float = 1.5e5          # cubic NES stiffness [N/m³]
    C_y2: float = 0.5            # NES damping [N s/m]
    k_n0: float = 0.0            # linear NES stiffness [N/m]

    def __post_init__(self) -> None:
        check_value("mass_ratio", self.mass_ratio, low=0.0, high=1.0)
        check_value("location", self.location, unit="semichords")
        check_value("k_n2", self.k_n2, low=0.0, unit="N/m³")
        check_value("C_y2", self.C_y2, low=0.0, unit="N s/m")
        check_value("k_n0", self.k_n0, low=0.0, unit="N/m")

    @classmethod
    def from_keywords(cls, **keywords: float) -> NESParams:
        """An NES from the env / command-line vocabulary (``nes_mass_ratio``,
        ``nes_location``, ``nes_stiffness``, ``nes_damping``, ``nes_linear_stiffness``);
        an error names the keyword the caller wrote."""
        fields_of = {v: k for k, v in NES_KEYWORDS.items()}
        unknown = sorted(set(keywords) - set(fields_of))
        if unknown:
            raise ParameterError(unknown[0], keywords[unknown[0]],
                                 "one of " + ", ".join(NES_KEYWORDS.values()))
        try:
            return cls(**{fields_of[k]: v for k, v in keywords.items()})
        except ParameterError as err:
            raise ParameterError(NES_KEYWORDS[err.name], err.value, err.valid) from None

    def keywords(self) -> dict[str, float]:
        """The NES in the env / command-line vocabulary (inverse of :meth:`from_keywords`)."""
        return {kw: getattr(self, name) for name, kw in NES_KEYWORDS.items()}

    @property
    def active(self) -> bool:
        return self.mass_ratio > 0.0


# The env / command-line keyword of each NESParams field (the glossary's two vocabularies).
NES_KEYWORDS = {"mass_ratio": "nes_mass_ratio", "location": "nes_location",
                "k_n2": "nes_stiffness", "C_y2": "nes_damping", "k_n0": "nes_linear_stiffness"}

NES_TABLE2 = NESParams()
NO_NES = NESParams(mass_ratio=0.0)


@dataclass(frozen=True)
class DivergenceBounds:
    """Absolute state bounds beyond which a trajectory counts as diverged.

    Generous by default: the paper's subcritical wing with c_s = 0 has a physical LCO of
    |θ| ≈ 2 rad, which must not be flagged; the supercritical wing escaping its potential
    well (|θ| → ∞) must be.
    """

    h: float = 2.0               # [m]
    theta: float = 10.0          # [rad]
    y2: float = 2.0              # [m]
    h_dot: float = 1.0e3         # [m/s]
    theta_dot: float = 1.0e4     # [rad/s]
    y2_dot: float = 1.0e3        # [m/s]

    def __post_init__(self) -> None:
        for f in fields(self):
            check_value(f"bound_{f.name}", getattr(self, f.name), low=0.0, low_open=True)

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=np.float64)


# Layout of the packed parameter vector read by the compiled kernels (dynamics.py).
PARAM_NAMES = (
    "m1", "I_e", "b", "a", "e", "k_h0", "k_h1", "k_h2", "k_theta0", "k_theta1", "k_theta2",
    "C_h", "C_theta", "rho", "cs", "cl_alpha", "U", "m2", "d", "k_n0", "k_n2", "C_y2", "exact",
)
P = {name: i for i, name in enumerate(PARAM_NAMES)}
N_PARAMS = len(PARAM_NAMES)

MODELS = ("exact", "small-angle")


@dataclass(frozen=True)
class System:
    """A wing, its NES and the kinematic model: what every integrator and analysis takes.

    ``model="exact"`` keeps cos θ and sin θ (Eqs. 1–3, the default); ``"small-angle"`` uses
    cos θ ≈ 1 − θ²/2, sin θ ≈ θ (Eqs. 10–12).
    """

    wing: WingParams = field(default_factory=lambda: WING_PRESETS["subcritical"])
    nes: NESParams = NES_TABLE2
    model: str = "exact"

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise ParameterError("model", self.model, "one of " + ", ".join(MODELS))
        lo, hi = self.wing.nes_location_range
        # the chord ends are 1 ± a, so a location typed as the documented 1.6847 must pass
        # although 1 − a rounds to 1.6846999999999999
        tol = 1e-9
        if self.nes.active and not lo - tol <= self.nes.location <= hi + tol:
            raise ParameterError(
                "nes_location", self.nes.location,
                f"[{lo:.4f}, {hi:.4f}] (the chord, from the elastic axis)", "semichords")

    @property
    def m2(self) -> float:
        """NES mass [kg]."""
        return self.nes.mass_ratio * self.wing.m1

    @property
    def d(self) -> float:
        """NES position from the elastic axis, positive aft [m]."""
        return self.nes.location * self.wing.b

    def pack(self, speed: float) -> np.ndarray:
        """The float64 parameter vector the kernels read, at flight speed ``speed`` [m/s]."""
        check_value("speed", speed, low=0.0, low_open=True, unit="m/s")
        p = _packed(self).copy()
        p[P["U"]] = float(speed)
        return p

    def replace(self, **changes: object) -> System:
        return replace(self, **changes)


@lru_cache(maxsize=1024)
def _packed(system: System) -> np.ndarray:
    """:meth:`System.pack` without the speed (cached: systems are frozen)."""
    values = asdict(system.wing)
    values.update(U=0.0, m2=system.m2, d=system.d, k_n0=system.nes.k_n0,
                  k_n2=system.nes.k_n2, C_y2=system.nes.C_y2,
                  exact=1.0 if system.model == "exact" else 0.0)
    out = np.array([values[name] for name in PARAM_NAMES], dtype=np.float64)
    out.flags.writeable = False
    return out
