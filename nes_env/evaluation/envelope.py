"""The flight envelope of a policy: the highest speed at which it suppresses flutter.

A sweep flies the same reset gusts (a suite's scenarios, each with its seed) at every speed
of a grid and judges each episode by its end (:func:`suppression`):

- ``"failed"``: a structural limit was reached (or the state diverged);
- ``"growing"``: the pitch peak of the last window exceeds the one of the window before by
  more than ``growth`` (the motion is still building up: flutter, not yet at a limit);
- ``"lco"``: bounded, but its pitch peak over the last window exceeds ``lco_amplitude``;
- ``"suppressed"``: none of these — the motion decayed, or settled to a bounded LCO below
  ``lco_amplitude``.

The policy's envelope speed (:func:`envelope_speed`) is the highest speed of the grid up to
which every speed suppressed every gust (the envelope is the contiguous range from the
lowest speed: a speed above a lost one does not count).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ..params import check_value
from .rollouts import Rollout
from .suites import Scenario

__all__ = ["KINDS", "at_speed", "envelope_speed", "strongest_gusts", "suppression"]

KINDS = ("suppressed", "lco", "growing", "failed")


def strongest_gusts(scenarios: Sequence[Scenario], n: int) -> list[Scenario]:
    """The scenarios of the ``n`` strongest distinct reset gusts (peak U_ds, then the
    shorter gradient first, then the name): the ones that decide an envelope. Scenarios
    that differ only in name, speed, duration or seed fly the same episode at a sweep's
    speed (the seed draws only turbulence, a wing's spread and sensor noise): one is kept."""
    seen, out = set(), []
    for s in sorted(scenarios, key=lambda s: (-s.gust_amplitude, s.gust_length, s.name)):
        random = s.turbulence is not None or s.wing_uncertainty or s.sensor_noise
        key = (s.gust_amplitude, s.gust_length, s.wing, s.cs, repr(s.turbulence),
               s.wing_uncertainty, s.sensor_noise, s.seed if random else None)
        if key not in seen:
            seen.add(key)
            out.append(s)
    return out[:n]


def at_speed(scenarios: Sequence[Scenario], speed: float, duration: float | None = None
             ) -> list[Scenario]:
    """The scenarios flown at ``speed`` [m/s] (and for ``duration`` [s] if given): the same
    seeds, reset gusts and wings, named ``<name>@<speed>``."""
    check_value("speed", speed, low=1.0, high=200.0, unit="m/s")
    out = []
    for sc in scenarios:
        kw = {"speed": float(speed), "name": f"{sc.name}@{speed:g}"}
        if duration is not None:
            kw["duration"] = float(duration)
        out.append(replace(sc, **kw))
    return out


def suppression(rollout: Rollout, window: float = 3.0, lco_amplitude: float = 0.02,
                growth: float = 1.05) -> tuple[str, float]:
    """(kind, the pitch peak |θ| [rad] of the episode's last ``window`` [s]) of one episode
    (module doc: failed, growing, lco or suppressed)."""
    theta = np.abs(rollout.states[:, 1])
    if rollout.status != 0 or len(rollout.rewards) < rollout.planned_steps:
        return "failed", float(theta.max())
    n = max(1, round(window / rollout.control_dt))
    if 2 * n > len(theta) - 1:
        raise ValueError(f"window = {window!r} is invalid: valid range up to half the "
                         f"episode ({0.5 * (len(theta) - 1) * rollout.control_dt:g} s)")
    last, before = float(theta[-n:].max()), float(theta[-2 * n:-n].max())
    if last > growth * before and last > 0.1 * lco_amplitude:
        return "growing", last
    if last > lco_amplitude:
        return "lco", last
    return "suppressed", last


def envelope_speed(speeds: Sequence[float], suppressed: Sequence[bool]) -> float | None:
    """The highest of ``speeds`` (ascending) up to which every one is ``suppressed``; None if
    the lowest is not."""
    best = None
    for u, ok in zip(speeds, suppressed, strict=True):
        if not ok:
            break
        best = float(u)
    return best
