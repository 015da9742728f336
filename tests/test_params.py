import math

import numpy as np
import pytest

from baselines import PASSIVE_CONFIGS, passive_config
from nes_env.params import (
    NES_KEYWORDS,
    NES_TABLE2,
    NO_NES,
    PARAM_NAMES,
    DivergenceBounds,
    NESParams,
    ParameterError,
    System,
    WingParams,
    wing_preset,
)


def test_presets_follow_the_paper():
    t1 = wing_preset("table1")
    assert (t1.m1, t1.b, t1.I_e, t1.a, t1.e) == (2.049, 0.135, 0.0558, -0.6847, 0.0447)
    assert (t1.k_h0, t1.k_theta0, t1.C_h, t1.C_theta) == (2844.4, 6.833, 27.43, 0.036)
    assert t1.rho == 1.225
    sub = wing_preset("subcritical")
    assert (sub.k_theta1, sub.k_theta2, sub.k_h1, sub.k_h2) == (9.967, 67.685, 0.0, 0.0)
    sup = wing_preset("supercritical")
    assert (sup.k_theta1, sup.k_theta2) == (90.0, 0.0)
    assert (NES_TABLE2.mass_ratio, NES_TABLE2.C_y2, NES_TABLE2.k_n2, NES_TABLE2.k_n0) == (
        0.05, 0.5, 1.5e5, 0.0)
    assert wing_preset("subcritical", cs=0.3).cs == 0.3


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"m1": 0.0}, "m1"), ({"m1": -1.0}, "m1"), ({"I_e": 0.0}, "I_e"), ({"b": -0.1}, "b"),
        ({"k_h0": 0.0}, "k_h0"), ({"k_theta0": -2.0}, "k_theta0"), ({"C_h": -1.0}, "C_h"),
        ({"C_theta": -0.1}, "C_theta"), ({"rho": -1.0}, "rho"), ({"cs": math.nan}, "cs"),
        ({"k_theta2": math.inf}, "k_theta2"), ({"a": 1.5}, "a"),
    ],
)
def test_bad_wing_parameters_are_named(kwargs, name):
    with pytest.raises(ValueError, match=name) as err:
        WingParams(**kwargs)
    assert isinstance(err.value, ParameterError) and err.value.name == name
    assert repr(next(iter(kwargs.values())))[:3] in str(err.value)
    assert "valid range" in str(err.value)


def test_inertia_about_cg_must_be_positive():
    with pytest.raises(ParameterError, match=r"I_e = 0\.0558 .*> m1 e²"):
        WingParams(e=1.0)


@pytest.mark.parametrize(
    ("kwargs", "name", "keyword"),
    [
        ({"mass_ratio": -0.01}, "mass_ratio", "nes_mass_ratio"),
        ({"C_y2": -0.5}, "C_y2", "nes_damping"), ({"k_n2": -1.0}, "k_n2", "nes_stiffness"),
        ({"k_n0": math.nan}, "k_n0", "nes_linear_stiffness"),
        ({"location": math.inf}, "location", "nes_location"),
        ({"k_n2": "1e5"}, "k_n2", "nes_stiffness"),
    ],
)
def test_bad_nes_parameters_are_named_as_the_caller_wrote_them(kwargs, name, keyword):
    """NESParams names its own fields (paper symbols); the env / CLI vocabulary names its
    keywords: an error names what the caller wrote."""
    with pytest.raises(ParameterError, match=rf"^{name} = ") as err:
        NESParams(**kwargs)
    assert err.value.name == name
    (field, value), = kwargs.items()
    with pytest.raises(ParameterError, match=rf"^{keyword} = ") as err:
        NESParams.from_keywords(**{NES_KEYWORDS[field]: value})
    assert err.value.name == keyword
    nes = NESParams(mass_ratio=0.03, location=0.2, k_n2=2e4, C_y2=0.7, k_n0=5.0)
    assert NESParams.from_keywords(**nes.keywords()) == nes


def test_nes_location_must_lie_on_the_chord():
    wing = wing_preset("table1")
    lo, hi = wing.nes_location_range
    assert lo == pytest.approx(-1 - wing.a) and hi == pytest.approx(1 - wing.a)
    System(wing, NESParams(location=lo))
    with pytest.raises(ParameterError, match=r"nes_location = -0\.5 .*\[-0\.3153, 1\.6847\]"):
        System(wing, NESParams(location=-0.5))
    System(wing, NESParams(mass_ratio=0.0, location=-0.5))  # no NES: location irrelevant


@pytest.mark.parametrize("speed", [0.0, -3.0, math.nan])
def test_speed_must_be_positive(speed):
    with pytest.raises(ParameterError, match="speed"):
        System().pack(speed)


def test_pack_layout_and_units():
    s = System(wing_preset("table1"), NESParams(mass_ratio=0.03, location=0.3))
    p = s.pack(15.0)
    assert p.shape == (len(PARAM_NAMES),) and p.dtype == np.float64
    named = dict(zip(PARAM_NAMES, p, strict=True))
    assert named["U"] == 15.0
    assert named["m2"] == pytest.approx(0.03 * 2.049)
    assert named["d"] == pytest.approx(0.3 * 0.135)  # semichords → metres
    assert named["exact"] == 1.0
    assert System(model="small-angle").pack(1.0)[PARAM_NAMES.index("exact")] == 0.0
    with pytest.raises(ParameterError, match="model"):
        System(model="linear")


def test_bounds_and_unknown_preset():
    assert DivergenceBounds().as_array().shape == (6,)
    with pytest.raises(ParameterError, match="bound_theta"):
        DivergenceBounds(theta=0.0)
    with pytest.raises(ParameterError, match="wing"):
        wing_preset("glider")


def test_paper_passive_configurations():
    assert passive_config("no-nes") == NO_NES
    assert set(PASSIVE_CONFIGS) == {"no-nes"} | {
        f"paper-{p}pct-{w}" for p in (3, 5) for w in ("front", "center", "back")}
    c = passive_config("paper-3pct-back")
    assert (c.mass_ratio, c.location, c.k_n2, c.C_y2) == (0.03, 0.3, 1.5e5, 0.5)
    with pytest.raises(ParameterError, match="policy"):
        passive_config("active")
