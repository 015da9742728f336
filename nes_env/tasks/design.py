"""The passive-design task: which NES variables an action chooses, and how it maps them.

A design is a passive NES (mass ratio, location, cubic stiffness, damping) held through an
episode: it needs no power. :class:`DesignSpace` says which of the four the action chooses
(``design``; the others are fixed at the reference design, the env's ``nes_*`` keywords)
and how an action in [-1, 1] maps onto each range (stiffness in log10):

- ``centered=False`` (``AirfoilNESDesign-v0``): linearly onto the whole range, a = 0 its
  middle;
- ``centered=True`` (``-v1``): a = 0 is the reference design, a = ±1 the ends of the range,
  linearly in between on each side — so a policy that starts near zero starts at the
  reference (the best fixed design, say), and what it learns is how to depart from it.

With ``design=("stiffness", "damping")`` and the placement of the best passive NES this is
the **scheduled NES**: settings chosen for the flight condition at hand, held through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import NESParams, ParameterError

__all__ = ["DESIGN_VARIABLES", "DesignSpace"]

DESIGN_VARIABLES = ("mass_ratio", "location", "stiffness", "damping")
# the env keyword that fixes each variable (and is the reference of a centred action)
KEYWORD = {"mass_ratio": "nes_mass_ratio", "location": "nes_location",
           "stiffness": "nes_stiffness", "damping": "nes_damping"}
_FIELD = {"mass_ratio": "mass_ratio", "location": "location", "stiffness": "k_n2",
          "damping": "C_y2"}


def design_variables(design) -> tuple[str, ...]:
    """The chosen variables in canonical order (mass ratio, location, stiffness, damping)."""
    try:
        items = tuple(design) if not isinstance(design, str) else None
    except TypeError:
        items = None
    if not items or len(set(items)) != len(items) or any(v not in DESIGN_VARIABLES
                                                           for v in items):
        raise ParameterError("design", design, f"non-empty, distinct entries of "
                             f"{DESIGN_VARIABLES}")
    return tuple(v for v in DESIGN_VARIABLES if v in items)


@dataclass(frozen=True)
class DesignSpace:
    """The variables an action chooses, their ranges (``stiffness`` in N/m³, mapped in
    log10), the reference design (the fixed values, and the centre of a centred action)."""

    variables: tuple[str, ...]
    ranges: dict
    reference: NESParams
    centered: bool

    def _mapped(self, variable: str) -> tuple[float, float, float]:
        """(low, high, reference) in the space the action is linear in."""
        lo, hi = self.ranges[variable]
        ref = getattr(self.reference, _FIELD[variable])
        if variable == "stiffness":
            lo, hi, ref = np.log10(lo), np.log10(hi), np.log10(max(ref, 1e-300))
        return float(lo), float(hi), float(min(hi, max(lo, ref)))

    def nes(self, action: np.ndarray) -> NESParams:
        """The physical NES an action (one entry per chosen variable, in [-1, 1]) chooses."""
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
        values = {v: getattr(self.reference, _FIELD[v]) for v in DESIGN_VARIABLES}
        for a_k, variable in zip(a, self.variables, strict=True):
            lo, hi, ref = self._mapped(variable)
            if self.centered and a_k == 0.0:  # exactly the reference (no log round trip)
                continue
            if self.centered:
                x = ref + a_k * (hi - ref) if a_k >= 0.0 else ref + a_k * (ref - lo)
            else:  # the first release's mapping (kept bit for bit for v0)
                x = lo + 0.5 * (a_k + 1.0) * (hi - lo)
            if variable == "stiffness":
                values[variable] = float(10.0 ** x)
            else:
                values[variable] = float(np.clip(x, lo, hi))
        return NESParams(mass_ratio=values["mass_ratio"], location=values["location"],
                         k_n2=values["stiffness"], C_y2=values["damping"])

    def action(self, nes: NESParams) -> np.ndarray:
        """The action that chooses ``nes`` (inverse of :meth:`nes`, clipped to [-1, 1])."""
        out = []
        for variable in self.variables:
            lo, hi, ref = self._mapped(variable)
            x = getattr(nes, _FIELD[variable])
            x = np.log10(x) if variable == "stiffness" else x
            if self.centered:
                a = (x - ref) / (hi - ref) if x >= ref else (x - ref) / (ref - lo)
            else:
                a = 2.0 * (x - lo) / (hi - lo) - 1.0
            out.append(a if np.isfinite(a) else 0.0)
        return np.clip(np.array(out, dtype=np.float32), -1.0, 1.0)
