"""Figures of tire behaviour: slip curves (thesis Fig. 6.2-6.6) and contributions (Fig. 6.7-6.12).

Every function returns a matplotlib Figure and, given ``path``, writes it atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .io.atomic import atomic_path

__all__ = ["save_figure", "slip_curves_figure", "contributions_figure"]


def _pyplot():
    import matplotlib  # lazy: matplotlib only when plotting

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting

    return plt


def save_figure(fig, path, dpi: int = 130, close: bool = False) -> Path:
    """Write ``fig`` to ``path`` atomically (format from the suffix, PNG without one).

    The figure goes to a temporary file in the same folder and is ``os.replace``-d onto ``path``,
    so a reader never sees half a figure; ``close=True`` also releases it from pyplot.
    """

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=path.suffix.lstrip(".") or "png")
    if close:
        import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting
        plt.close(fig)
    return path


def _slip_axis(curve):
    if curve.direction == "longitudinal":
        return curve.slip, "slip ratio s [-] (Eq. 4.3; < 0 braking)"
    return np.rad2deg(curve.slip), "slip angle [deg]"


def slip_curves_figure(curves, title: str, show_components: bool = True, path=None):
    """Overlay slip curves (one per model) and, for one composed model, its effects' shares.

    Parameters
    ----------
    curves : list of SlipCurve
        Curves of one direction.
    title : str
        Names tire, snow, depth and load.
    show_components : bool
        Draw each effect of the last curve as thin dashed lines.
    path : path-like, optional
        Where to write the figure.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for curve in curves:
        x, xlabel = _slip_axis(curve)
        ax.plot(x, curve.force_N / curve.Fz_N, lw=2, label=curve.model)
    if show_components and curves and len(curves[-1].components) > 1:
        last = curves[-1]
        x, _ = _slip_axis(last)
        for name, f in last.components.items():
            ax.plot(x, f / last.Fz_N, lw=1, ls="--", label=f"{last.model}: {name}")
    force = "Fx" if curves[0].direction == "longitudinal" else "Fy"
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"{force} / Fz [-]")
    ax.axhline(0, color="0.6", lw=0.8)
    ax.axvline(0, color="0.6", lw=0.8)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig


def contributions_figure(contributions: dict, title: str, path=None):
    """Bar chart of each effect's force at the peak, per case (braking, traction, steering)."""
    plt = _pyplot()
    cases = list(contributions)
    effects = list(next(iter(contributions.values()))["components"])
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    width = 0.8 / len(effects)
    x = np.arange(len(cases))
    for i, effect in enumerate(effects):
        values = [contributions[c]["components"][effect] for c in cases]
        ax.bar(x + (i - (len(effects) - 1) / 2) * width, values, width, label=effect)
    ax.set_xticks(x, [f"{c}\n(total {contributions[c]['total_N']:.0f} N)" for c in cases])
    ax.set_ylabel("force at peak, towards traction / braking / turn [N]")
    ax.axhline(0, color="0.4", lw=0.8)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path)
    return fig
