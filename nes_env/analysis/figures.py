"""Figures: Fig. 3 (eigenvalues vs U), Fig. 4 (U_f vs NES location), bifurcation diagrams.

Each is a result object that draws itself (:class:`EigenvalueLoci`, :class:`FlutterMap`,
:class:`BifurcationDiagram`: ``.plot()`` a Figure, ``.save(path)``), computed by
:func:`eigenvalue_loci`, :func:`flutter_map` or a sweep; the ``plot_*`` functions compute
and save in one call.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..params import System
from ..plotting import save_figure, subplots
from .flutter import FlutterResult, eigenvalue_sweep, flutter_speed, flutter_speed_vs_location

__all__ = ["BifurcationDiagram", "EigenvalueLoci", "FlutterMap", "eigenvalue_loci", "flutter_map",
           "paper_figures", "plot_bifurcation", "plot_eigenvalues", "plot_flutter_vs_location",
           "plot_superposed"]


def _save(fig, path: str | Path, title: str = "", overwrite: bool = False) -> Path:
    return save_figure(fig, path, overwrite=overwrite, dpi=120, title=title)


class _Plottable:
    """A computed result that draws itself (python-control's pattern): :meth:`plot` gives a
    matplotlib Figure (no pyplot, no backend chosen), :meth:`save` writes it atomically."""

    title: str = ""

    def plot(self):
        raise NotImplementedError

    def save(self, path: str | Path, *, overwrite: bool = False) -> Path:
        return _save(self.plot(), path, self.title, overwrite)


@dataclass
class EigenvalueLoci(_Plottable):
    """Fig. 3: the eigenvalues of B(U) at ``speeds`` [m/s] and the flutter point."""

    speeds: np.ndarray
    eigenvalues: np.ndarray  # (len(speeds), n) complex [1/s]
    flutter: FlutterResult
    title: str = ""

    def plot(self):
        lam, speeds, u_f = self.eigenvalues, self.speeds, self.flutter
        fig, (ax_re, ax_im) = subplots(1, 2, figsize=(10, 4), constrained_layout=True)
        for k in range(lam.shape[1]):
            ax_re.plot(speeds, lam[:, k].real, lw=1.2)
            ax_im.plot(speeds, lam[:, k].imag, lw=1.2)
        ax_re.axhline(0.0, color="k", lw=0.6)
        for ax in (ax_re, ax_im):
            ax.axvline(u_f.speed, color="grey", ls="--", lw=0.8)
            ax.set_xlabel("U [m/s]")
        ax_re.set_ylabel("Re λ [1/s]")
        ax_im.set_ylabel("Im λ [rad/s]")
        ax_re.set_ylim(-30, 10)
        ax_re.set_title(f"U_f = {u_f.speed:.3f} m/s")
        ax_im.set_title(f"ω_f = {u_f.frequency:.3f} rad/s")
        return fig


def eigenvalue_loci(system: System, *, u_max: float = 30.0, n: int = 301) -> EigenvalueLoci:
    """The eigenvalues of B(U) for U in (0, u_max] m/s (Fig. 3)."""
    speeds = np.linspace(u_max / n, u_max, n)
    return EigenvalueLoci(speeds, eigenvalue_sweep(system, speeds),
                          flutter_speed(system, u_max=max(u_max, 40.0)))


@dataclass
class FlutterMap(_Plottable):
    """Fig. 4: U_f [m/s] (dampings × mass ratios × locations) over the NES location."""

    locations: np.ndarray
    mass_ratios: tuple
    dampings: tuple
    speeds: np.ndarray
    title: str = ""

    def plot(self):
        fig, axes = subplots(1, len(self.dampings), figsize=(4 * len(self.dampings), 3.6),
                             constrained_layout=True, sharey=True)
        for ax, c, u_f in zip(np.atleast_1d(axes), self.dampings, self.speeds, strict=True):
            for mu, row in zip(self.mass_ratios, u_f, strict=True):
                ax.plot(self.locations, row, marker="o", ms=3, label=f"m2/m1 = {100 * mu:g} %")
            ax.set_title(f"C_y2 = {c:g} N s/m")
            ax.set_xlabel("d [semichords from the elastic axis]")
        np.atleast_1d(axes)[0].set_ylabel("U_f [m/s]")
        np.atleast_1d(axes)[0].legend()
        return fig


def flutter_map(system: System, *, mass_ratios=(0.01, 0.03, 0.05), dampings=(0.01, 0.1, 1.0),
                n_locations: int = 21) -> FlutterMap:
    """Flutter speed vs NES location d [semichords] for mass ratios and C_y2 values."""
    lo, hi = system.wing.nes_location_range
    locations = np.linspace(lo, hi, n_locations)
    speeds = np.array([flutter_speed_vs_location(
        system.replace(nes=replace(system.nes, C_y2=float(c))), locations,
        np.asarray(mass_ratios)) for c in dampings])
    return FlutterMap(locations, tuple(mass_ratios), tuple(dampings), speeds)


@dataclass
class BifurcationDiagram(_Plottable):
    """RMS of θ, h (and y2) vs U: sweeps as markers (▲ up, ▼ down; ○ started from rest at
    each speed, in closed-loop diagrams), continued orbits as lines (solid stable, dotted
    unstable, dashed unstable by period doubling: the attractor next to it is subharmonic
    — period 2, 4, … or irregular) — the layout of the paper's Figs. 5–7, 10–13.
    ``changes`` (from :func:`~nes_env.analysis.continuation.stability_changes`) are marked
    on the branch: ○ fold, □ torus, ◇ period doubling."""

    points: list
    changes: tuple = ()
    title: str = ""
    with_nes: bool = False

    def plot(self):
        points, changes = self.points, self.changes
        keys = [("rms_theta", "RMS θ [rad]"), ("rms_h", "RMS h [m]")]
        if self.with_nes:
            keys.append(("rms_y2", "RMS y2 [m]"))
        fig, axes = subplots(1, len(keys), figsize=(4.6 * len(keys), 3.8),
                             constrained_layout=True)
        cont = [p for p in points if p.branch == "continuation"]
        for ax, (key, label) in zip(np.atleast_1d(axes), keys, strict=True):
            for branch, marker, color, name in (
                    ("start", "o", "0.55", "from rest"), ("up", "^", "tab:red", "sweep up"),
                    ("down", "v", "tab:blue", "sweep down")):
                pts = [p for p in points if p.branch == branch and p.kind != "diverged"]
                if pts or branch != "start":
                    ax.plot([p.speed for p in pts], [getattr(p, key) for p in pts], marker,
                            ms=4, ls="none", color=color, label=name, mfc="none")
            if cont:
                u = np.array([p.speed for p in cont])
                v = np.array([getattr(p, key) for p in cont])
                how = np.array([p.instability or "" for p in cont])
                st = np.array([p.stable for p in cont])
                pd = how == "period-doubling"
                for mask, style, name in ((st, "k-", "LCO, stable"),
                                          (~st & ~pd, "k:", "LCO, unstable"),
                                          (pd, "k--", "LCO, unstable (period doubling)")):
                    if mask.any():
                        ax.plot(np.where(mask, u, np.nan), np.where(mask, v, np.nan), style,
                                lw=1.4 if style != "k--" else 0.9, label=name)
            for kind, marker in (("fold", "o"), ("torus", "s"), ("period-doubling", "D")):
                at = [c.orbit for c in changes if c.kind == kind]
                if at:
                    ax.plot([o.speed for o in at], [getattr(o, key) for o in at], marker, ms=5,
                            mfc="none", mec="tab:green", ls="none", label=kind)
            ax.set_xlabel("U [m/s]")
            ax.set_ylabel(label)
        np.atleast_1d(axes)[0].legend(fontsize=8)
        return fig


def plot_eigenvalues(system: System, path: str | Path, *, u_max: float = 30.0,
                     n: int = 301, overwrite: bool = False) -> Path:
    """Fig. 3 drawn to ``path``: :func:`eigenvalue_loci` saved."""
    return eigenvalue_loci(system, u_max=u_max, n=n).save(path, overwrite=overwrite)


def plot_flutter_vs_location(system: System, path: str | Path, *,
                             mass_ratios=(0.01, 0.03, 0.05), dampings=(0.01, 0.1, 1.0),
                             n_locations: int = 21, overwrite: bool = False) -> Path:
    """Fig. 4 drawn to ``path``: :func:`flutter_map` saved."""
    return flutter_map(system, mass_ratios=mass_ratios, dampings=dampings,
                       n_locations=n_locations).save(path, overwrite=overwrite)


def plot_bifurcation(points, path: str | Path, *, title: str = "", with_nes: bool = False,
                     changes=(), overwrite: bool = False) -> Path:
    """A :class:`BifurcationDiagram` of ``points`` drawn to ``path``."""
    return BifurcationDiagram(list(points), tuple(changes), title, with_nes).save(
        path, overwrite=overwrite)


def plot_superposed(diagrams: dict, path: str | Path, *, title: str = "",
                    overwrite: bool = False) -> Path:
    """Fig. 13: RMS θ and h of several configurations (label → sweep points) superposed."""
    fig, axes = subplots(1, 2, figsize=(9.5, 3.8), constrained_layout=True)
    markers = ("+", "*", "o", "s", "x")
    for (label, points), m in zip(diagrams.items(), markers, strict=False):
        for ax, key in zip(axes, ("rms_theta", "rms_h"), strict=True):
            pts = [p for p in points if p.branch in ("up", "down") and p.kind != "diverged"]
            ax.plot([p.speed for p in pts], [getattr(p, key) for p in pts], m, ms=5,
                    ls="none", label=label, mfc="none")
    axes[0].set_ylabel("RMS θ [rad]")
    axes[1].set_ylabel("RMS h [m]")
    for ax in axes:
        ax.set_xlabel("U [m/s]")
    axes[0].legend(fontsize=8)
    return _save(fig, path, title, overwrite)


def paper_figures(out_dir: str | Path, *, settle: float = 60.0,
                  overwrite: bool = False) -> list[Path]:
    """Reproduce Figs. 3–7 and 10–13 of the paper into ``out_dir`` (fig3.png … fig13.png).

    Subcritical wing (Sect. 5.3) without NES (Fig. 5) and with the Table 2 NES at 3 % and
    5 % (d = −0.3 b, Figs. 6–7); supercritical wing (Sect. 5.4) without NES and with 3 % and
    5 % (Figs. 10–12) and the three sweeps superposed (Fig. 13). Every single diagram shows
    the sweeps and the LCO branch continued from the Hopf point (solid stable, dotted
    unstable).
    Sweeps start from θ0 = 0.01 and 0.3 rad (0.01 only for the supercritical wing, which a
    large disturbance throws out of its potential well)."""
    from dataclasses import replace as _replace

    from ..params import NES_TABLE2, NO_NES, wing_preset
    from .bifurcation import sweep
    from .continuation import diagram_branch

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [plot_eigenvalues(System(wing_preset("table1"), NO_NES), out / "fig3.png",
                              overwrite=overwrite),
             plot_flutter_vs_location(System(wing_preset("table1"), NES_TABLE2),
                                      out / "fig4.png", overwrite=overwrite)]

    def diagram(system, pts, speeds, path, **kw):
        """Sweeps plus the Hopf branch and its stability changes, drawn to ``path``."""
        branch, changes = diagram_branch(system, u_min=float(speeds[0]),
                                         u_max=float(speeds[-1]), max_points=800)
        return plot_bifurcation(pts + branch, path, changes=changes, overwrite=overwrite, **kw)

    sub = wing_preset("subcritical")
    speeds = np.arange(10.0, 22.01, 0.2)  # down to below the folds (11.3–11.7 m/s)
    bare = System(sub, NO_NES)
    pts = sweep(bare, speeds, amplitudes=(0.01, 0.3), settle=settle)
    paths.append(diagram(bare, pts, speeds, out / "fig5.png",
                         title="Fig. 5: subcritical wing, no NES"))
    for fig, mu in (("fig6.png", 0.03), ("fig7.png", 0.05)):
        system = System(sub, _replace(NES_TABLE2, mass_ratio=mu))
        pts = sweep(system, speeds, amplitudes=(0.01, 0.3), settle=settle)
        paths.append(diagram(system, pts, speeds, out / fig, with_nes=True,
                             title=f"{fig[:-4].capitalize()}: subcritical wing, "
                                   f"NES {100 * mu:g} % at d = −0.3 b"))
    sup = wing_preset("supercritical")
    speeds = np.arange(17.0, 22.01, 0.1)
    diagrams = {}
    for fig, mu in (("fig10.png", 0.0), ("fig11.png", 0.03), ("fig12.png", 0.05)):
        system = System(sup, _replace(NES_TABLE2, mass_ratio=mu) if mu else NO_NES)
        pts = sweep(system, speeds, amplitudes=(0.01,), settle=settle)
        diagrams[f"NES {100 * mu:g} %"] = pts
        paths.append(diagram(system, pts, speeds, out / fig, with_nes=mu > 0,
                             title=f"{fig[:-4].capitalize()}: supercritical wing, "
                                   f"NES {100 * mu:g} %"))
    paths.append(plot_superposed(diagrams, out / "fig13.png",
                                 title="Fig. 13: supercritical wing, NES 0 / 3 / 5 %",
                                 overwrite=overwrite))
    return paths
