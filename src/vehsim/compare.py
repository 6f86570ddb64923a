"""Every manoeuvre with every tire model: the comparison of thesis Sec. 6.4-6.5, and more.

:func:`run_comparison` runs the grid (manoeuvres x snow types x tire models), :func:`write_outputs`
writes one HDF5 file, a metrics CSV and the figures: time histories overlaid per manoeuvre (thesis
Fig. 6.13-6.15 style) and a stopping-distance bar chart per snow type and model.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .analysis.candidates import Candidate, Condition, load_user_effect, unknown_replacement
from .io.results import atomic_path, save_results
from .plots import save_figure
from .maneuvers import MANEUVERS, make_maneuver
from .tires import MODELS, make_tire
from .tires.models import _no_other_keywords, _renamed_tire_set
from .tires.plugin import PluginError
from .vehicle import VehicleParams, simulate
from .vehicle.compile_ahead import compile_ahead

__all__ = ["Comparison", "run_comparison", "write_outputs", "format_table", "with_user_effects", "DEFAULT_MANEUVERS",
           "DEFAULT_MODELS"]

#: Manoeuvres :func:`run_comparison` runs by default.
DEFAULT_MANEUVERS = ("sine-steer", "brake")
#: Tire models :func:`run_comparison` compares by default.
DEFAULT_MODELS = ("single", "double", "multi", "asphalt")
#: Metrics shown in the printed table, per manoeuvre kind (all metrics go to the CSV).
TABLE_METRICS = {"steering": ("peak_lateral_accel_mps2", "peak_yaw_rate_radps", "peak_sideslip_rad"),
                 "braking": ("stopping_distance_m", "stopping_time_s", "mean_deceleration_mps2")}


@dataclass
class Comparison:
    """Results of a comparison: ``results[(maneuver, snow, model)] -> SimulationResult``."""

    results: dict = field(default_factory=dict)
    snow_types: tuple = ()
    models: tuple = ()
    maneuvers: tuple = ()
    depth_m: float = 0.025

    def rows(self):
        """One dict per run: maneuver, snow, model, success and every metric."""
        out = []
        for (maneuver, snow, model), r in self.results.items():
            out.append({"maneuver": maneuver, "snow": snow if model != "asphalt" else "-", "model": model,
                        "success": r.success, "engine": r.attrs.get("engine", "?"),
                        "method": r.attrs.get("method", "?"), **r.metrics})
        return out


def with_user_effects(tire, effects, tire_set: str = "nordic", snow="D7", depth_m: float = 0.025,
                      skip_missing: bool = False):
    """``tire`` with user effects added, or swapped in for the effect each ``replaces``.

    Parameters
    ----------
    tire : TireModel
    effects : sequence
        ``"FILE.py:NAME"``, ``"module:NAME"``, effect objects, factories or
        :class:`~vehsim.analysis.candidates.Candidate` (loaded by
        :func:`~vehsim.analysis.candidates.load_user_effect`, as ``diagnose --effect``), each built
        for the condition ``(tire_set, snow, depth_m)``.
    skip_missing : bool
        Leave out an effect that replaces an effect ``tire`` does not have (e.g. a law for
        ``snow_snow`` on the single model) instead of raising.

    Raises
    ------
    ValueError
        A plug-in error (:class:`~vehsim.tires.plugin.PluginError`, naming the file and object) or
        an effect that replaces an effect the tire lacks (unless ``skip_missing``).
    """

    condition = Condition(tire_set, getattr(snow, "name", snow), float(depth_m))
    for spec in effects:
        candidate = spec if isinstance(spec, Candidate) else load_user_effect(spec)
        if candidate.replaces is not None and candidate.replaces not in tire.effect_names:
            if skip_missing:
                continue
            raise PluginError(unknown_replacement(candidate, tire.effect_names, tire.name))
        tire = tire.with_effect(candidate.effect(condition))
    return tire


def _check_names(kind, names, valid):
    unknown = [n for n in names if n not in valid]
    if unknown:
        raise ValueError(f"unknown {kind} {', '.join(map(repr, unknown))}; choose from {', '.join(valid)}")


def run_comparison(maneuvers=DEFAULT_MANEUVERS, models=DEFAULT_MODELS, snow=("D7",), depth_m=0.025,
                   tire_set: str | None = None, vehicle: VehicleParams | None = None, maneuver_options=None,
                   progress: bool = True, effects=(), **deprecated) -> Comparison:
    """Run every manoeuvre with every tire model on every snow type.

    Parameters
    ----------
    maneuvers : sequence of str
        Names in :data:`vehsim.maneuvers.MANEUVERS`.
    models : sequence of str
        Tire models (:data:`vehsim.tires.MODELS`); ``asphalt`` ignores the snow and runs once.
    snow : str or sequence of str
        Snow types, e.g. ``("D7",)``.
    depth_m : float
        Snow depth for the multi model [m].
    tire_set : {"nordic", "european"}, default "nordic"
        Parameter set of Tables 5.1/5.2 (``tire_type=`` is the deprecated name of this keyword).
    vehicle : VehicleParams, optional
        Default :class:`~vehsim.vehicle.VehicleParams`.
    maneuver_options : dict, optional
        ``{maneuver name: {parameter: value}}``.
    progress : bool
        Show a tqdm progress bar (on stderr).
    effects : sequence, optional
        User effects on every tire (:func:`with_user_effects`; an effect that replaces an effect a
        model lacks is left out of that model, and is an error if no model has it).

    Returns
    -------
    Comparison
        ``results[(maneuver, snow, model)]`` -> :class:`~vehsim.vehicle.SimulationResult`
        (snow ``"-"`` for asphalt); :func:`format_table` and :func:`write_outputs` report it.
    """
    tire_set = _renamed_tire_set(tire_set, deprecated, "run_comparison", old_name="tire_type")
    _no_other_keywords(deprecated, "run_comparison")
    snow = (snow,) if isinstance(snow, str) else tuple(snow)
    maneuvers, models = tuple(maneuvers), tuple(models)
    _check_names("manoeuvre", maneuvers, list(MANEUVERS))
    _check_names("tire model", models, list(MODELS))
    options = dict(maneuver_options or {})
    effects = _loaded(effects, models, tire_set, snow[0], depth_m)
    jobs = []
    for name in maneuvers:
        man = make_maneuver(name, **options.get(name, {}))
        for s in snow:
            for model in models:
                if model == "asphalt" and s != snow[0]:
                    continue
                jobs.append((name, man, s, model, s if model != "asphalt" else "-"))   # asphalt ignores the snow
    tires = {}
    for name, man, s, model, label in jobs:
        if (model, label) not in tires:
            tires[(model, label)] = with_user_effects(make_tire(model, tire_set=tire_set, snow=s, depth_m=depth_m),
                                                      effects, tire_set, s, depth_m, skip_missing=True)
    out = Comparison(snow_types=snow, models=models, maneuvers=maneuvers, depth_m=depth_m)
    bar = None
    if progress:
        from tqdm import tqdm  # lazy: tqdm only for a progress bar
        bar = tqdm(total=len(jobs), desc="vehsim compare", unit="run")
        bar.set_postfix_str("compiling the model structures not in the cache")
    try:
        # a first run compiles each structure: a share of them in a helper process, on the other core
        compile_ahead([(man, tires[(model, label)], vehicle or VehicleParams(), None)
                       for name, man, s, model, label in jobs])
        for name, man, s, model, label in jobs:
            if bar is not None:
                bar.set_postfix_str(f"{name} {model} {'' if label == '-' else label}".strip())
            out.results[(name, label, model)] = simulate(man, tire=tires[(model, label)], vehicle=vehicle)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return out


def _loaded(effects, models, tire_set, snow, depth_m):
    """``effects`` as candidates, loaded once; an effect replacing an effect no model has is an error."""

    loaded = [e if isinstance(e, Candidate) else load_user_effect(e) for e in effects]
    names = sorted({n for m in models for n in make_tire(m, tire_set=tire_set, snow=snow, depth_m=depth_m).effect_names})
    for c in loaded:
        if c.replaces is not None and c.replaces not in names:
            raise PluginError(unknown_replacement(c, names, ",".join(models)))
    return loaded


def _fmt(value):
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.3f}"
    return str(value)


def format_table(comparison: Comparison) -> str:
    """Plain-text metrics table, one block per manoeuvre."""
    lines = []
    for name in comparison.maneuvers:
        kind = MANEUVERS[name].kind
        cols = TABLE_METRICS.get(kind, TABLE_METRICS["steering"])
        rows = [r for r in comparison.rows() if r["maneuver"] == name]
        header = ["model", "snow", *cols, "ok", "engine"]
        body = [[r["model"], r["snow"], *(_fmt(r.get(c, float("nan"))) for c in cols), _fmt(r["success"]),
                 f"{r['engine']}/{r['method']}"] for r in rows]
        widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(header)]
        lines.append(f"{name}:")
        lines.append("  " + "  ".join(h.rjust(w) for h, w in zip(header, widths)))
        lines.extend("  " + "  ".join(c.rjust(w) for c, w in zip(b, widths)) for b in body)
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def _write_csv(path, rows):
    keys = ["maneuver", "snow", "model", "success"]
    for r in rows:
        keys.extend(k for k in r if k not in keys)
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=keys, restval="")
            writer.writeheader()
            writer.writerows(rows)


def _save_figure(fig, path):
    save_figure(fig, path, dpi=120)


def _overlay_figure(comparison, name):
    import matplotlib  # lazy: matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting

    kind = MANEUVERS[name].kind
    runs = {k: r for k, r in comparison.results.items() if k[0] == name}
    if kind == "braking":
        panels = (("vx", "speed [km/h]", lambda r: r.states["vx"] * 3.6),
                  ("X", "distance [m]", lambda r: r.states["X"] - r.states["X"][0]))
        v0 = next(iter(runs.values())).attrs["maneuver"]["initial_speed_mps"] * 3.6
        title = f"Straight-line braking from {v0:.0f} km/h (cf. thesis Fig. 6.15)"
    else:
        panels = (("ay", "lateral acceleration [m/s$^2$]", lambda r: r.signals["ay"]),
                  ("yaw_rate", "yaw rate [deg/s]", lambda r: np.rad2deg(r.states["yaw_rate"])))
        title = f"{name}: lateral acceleration and yaw rate (cf. thesis Fig. 6.13-6.14)"
    fig, axes = plt.subplots(len(panels), 1, figsize=(8, 6), sharex=True)
    for (man, snow, model), r in runs.items():
        label = model if model == "asphalt" else f"{model} ({snow}, {comparison.depth_m * 1e3:.0f} mm)"
        for ax, (_, ylabel, fn) in zip(axes, panels):
            ax.plot(r.t, fn(r), label=label, lw=1.4, ls="-" if r.success else ":")
    for ax, (_, ylabel, _) in zip(axes, panels):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def _stopping_bar_figure(comparison, name):
    import matplotlib  # lazy: matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting

    snows = list(comparison.snow_types)
    models = [m for m in comparison.models if m != "asphalt"]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    width = 0.8 / max(len(models), 1)
    x = np.arange(len(snows))
    for i, model in enumerate(models):
        values = [comparison.results[(name, s, model)].metrics.get("stopping_distance_m", np.nan) for s in snows]
        bars = ax.bar(x + (i - (len(models) - 1) / 2) * width, values, width, label=model)
        ax.bar_label(bars, fmt="%.1f", fontsize=7)
    if "asphalt" in comparison.models:
        d = comparison.results[(name, "-", "asphalt")].metrics.get("stopping_distance_m", np.nan)
        ax.axhline(d, color="k", ls="--", lw=1, label=f"asphalt ({d:.1f} m)")
    ax.set_xticks(x, [f"{s}, {comparison.depth_m * 1e3:.0f} mm" for s in snows])
    ax.set_xlabel("snow type")
    ax.set_ylabel("stopping distance [m]")
    v0 = next(r for k, r in comparison.results.items() if k[0] == name).attrs["maneuver"]["initial_speed_mps"] * 3.6
    ax.set_title(f"Stopping distance from {v0:.0f} km/h per snow type and tire model")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def write_outputs(comparison: Comparison, out_dir, plots: bool = True) -> dict:
    """Write ``results.h5``, ``metrics.csv`` and the figures into ``out_dir``; returns the paths."""
    import matplotlib  # lazy: matplotlib only when plotting
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    results = {f"{m}/{s}/{model}": r for (m, s, model), r in comparison.results.items()}
    paths["h5"] = save_results(out / "results.h5", results, metadata={
        "kind": "comparison", "maneuvers": list(comparison.maneuvers), "models": list(comparison.models),
        "snow_types": list(comparison.snow_types), "depth_m": comparison.depth_m})
    paths["csv"] = out / "metrics.csv"
    _write_csv(paths["csv"], comparison.rows())
    if plots:
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting
        for name in comparison.maneuvers:
            fig = _overlay_figure(comparison, name)
            paths[f"{name}.png"] = out / f"{name}.png"
            _save_figure(fig, paths[f"{name}.png"])
            plt.close(fig)
            if MANEUVERS[name].kind == "braking":
                fig = _stopping_bar_figure(comparison, name)
                paths[f"{name}-stopping-distance.png"] = out / f"{name}-stopping-distance.png"
                _save_figure(fig, paths[f"{name}-stopping-distance.png"])
                plt.close(fig)
    return paths
