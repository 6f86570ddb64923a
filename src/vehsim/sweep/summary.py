"""Summary of a sweep: a table (text and CSV) and figures of metrics against a swept parameter.

The default figure is the thesis's Fig. 6.16 generalised: a metric (stopping distance, peak
braking force, ...) against the swept numeric parameter (void ratio first, if swept), one line
per value of the other swept parameters (snow type first). ``[summary]`` in the spec chooses
``x``, ``group`` and ``metrics`` explicitly.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import h5py

from ..io.atomic import write_text_atomic
from ..plots import save_figure
from .cases import metric_unit
from .spec import SweepSpec, parse_spec
from .store import StoredCase, read_results

__all__ = ["varied_parameters", "summary_table", "write_summary", "plot_metric", "HEADLINE_METRICS"]

#: Metrics shown by default, per kind, in this order (those a case reports).
HEADLINE_METRICS = {
    "tire": ("peak_braking_force_N", "peak_traction_force_N", "peak_lateral_force_N",
             "longitudinal_slip_stiffness_N", "cornering_stiffness_N_per_rad"),
    "maneuver": ("stopping_distance_m", "stopping_time_s", "mean_deceleration_mps2",
                 "peak_lateral_accel_mps2", "peak_yaw_rate_radps"),
}
_PREFERRED_X = ("geometry.void_ratio", "snow.depth_m", "maneuver.speed_kmh")
_PREFERRED_GROUP = ("snow.type", "tire.model", "tire.type")


def _distinct(cases, key):
    return list(dict.fromkeys(json.dumps(c.params.get(key)) for c in cases))


def varied_parameters(cases: list[StoredCase]) -> list[str]:
    """Parameters with more than one value across ``cases``, preferred names first."""
    keys = sorted({k for c in cases for k in c.params})
    varied = [k for k in keys if len(_distinct(cases, k)) > 1]
    order = {k: i for i, k in enumerate(_PREFERRED_X + _PREFERRED_GROUP)}
    return sorted(varied, key=lambda k: (order.get(k, len(order)), k))


def _is_numeric(cases, key):
    values = [c.params.get(key) for c in cases]
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _label(name: str) -> str:
    unit = metric_unit(name)
    return f"{name} [{'-' if unit == '1' else unit}]" if unit != "unspecified" else name


def _format(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "" if value is None else str(value)


def _choices(cases, kind, spec_summary, x=None, group=None, metrics=None):
    varied = varied_parameters(cases)
    x = x or spec_summary.get("x") or next((k for k in varied if _is_numeric(cases, k)), None)
    group = group or spec_summary.get("group") or next((k for k in varied if k != x), None)
    available = list(dict.fromkeys(m for c in cases for m in c.metrics))
    wanted = metrics or spec_summary.get("metrics") or [m for m in HEADLINE_METRICS.get(kind, ()) if m in available]
    if not wanted:
        wanted = available[:4]
    unknown = [m for m in wanted if m not in available]
    if unknown and available:
        raise ValueError(f"metric(s) {', '.join(unknown)} are not in the results; they have: {', '.join(available)}")
    return varied, x, group, list(wanted)


def summary_table(cases: list[StoredCase], metrics=None, params=None) -> str:
    """Fixed-width text table: one row per case, the swept parameters and the chosen metrics."""
    params = params if params is not None else varied_parameters(cases)
    metrics = metrics if metrics is not None else sorted({m for c in cases for m in c.metrics})
    header = ["case"] + list(params) + [_label(m) for m in metrics] + ["status"]
    rows = []
    for c in cases:
        status = c.status if c.status == "done" else f"failed: {c.error[:60]}"
        rows.append([str(c.index + 1)] + [_format(c.params.get(p)) for p in params]
                    + [_format(c.metrics.get(m)) for m in metrics] + [status])
    widths = [max(len(r[i]) for r in [header] + rows) for i in range(len(header))]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths)) for r in rows]
    return "\n".join(lines) + "\n"


def _atomic_write_text(path: Path, text: str):
    write_text_atomic(path, text)


def _csv_text(cases, params, metrics):
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["case", "key"] + list(params) + [_label(m) for m in metrics] + ["status", "attempts", "error"])
    for c in cases:
        writer.writerow([c.index + 1, c.key] + [c.params.get(p, "") for p in params]
                        + [repr(c.metrics[m]) if m in c.metrics else "" for m in metrics]
                        + [c.status, c.attempts, c.error])
    return buf.getvalue()


#: Most lines a summary figure labels one by one. With more (a grid sweep has one line per
#: combination of its other parameters: 500 in ``sine_steer_10000.toml``) the lines are coloured by
#: the group parameter instead: a 500-entry legend covered the axes and took ~10 s to draw.
MAX_LABELLED_LINES = 12


def plot_metric(cases: list[StoredCase], metric: str, x: str | None, group: str | None, title: str, ax=None):
    """Plot ``metric`` against parameter ``x``, one line per value of the other swept parameters.

    Up to :data:`MAX_LABELLED_LINES` lines each get a legend entry; with more, each line is drawn
    thin and coloured by the group parameter (the first of the others): a colour bar for a numeric
    one, a legend entry per value otherwise. Without a numeric ``x``, draws a bar per case
    grouped by ``group``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib  # lazy: matplotlib only when plotting
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting

    done = [c for c in cases if c.status == "done" and metric in c.metrics]
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.0, 4.5))
    else:
        fig = ax.figure
    others = [k for k in varied_parameters(done) if k != x]
    if group in others:
        others.remove(group)
        others.insert(0, group)
    labelled = True                 # each line its own legend entry (False: coloured by the group parameter)
    if x is not None:
        lines: dict[str, list] = {}
        colour_value = {}
        for c in done:
            label = ", ".join(f"{k}={_format(c.params.get(k))}" for k in others) or metric
            lines.setdefault(label, []).append((c.params[x], c.metrics[metric]))
            colour_value[label] = c.params.get(others[0]) if others else None
        labelled = len(lines) <= MAX_LABELLED_LINES
        colours = None if labelled else _line_colours(done, others[0], colour_value, fig, ax)
        for label, points in lines.items():
            points.sort()
            xs, ys = zip(*points)
            if labelled:
                ax.plot(xs, ys, marker="o", label=label)
            else:
                ax.plot(xs, ys, color=colours[label], linewidth=0.8, alpha=0.6)
        ax.set_xlabel(_label(x))
        if not labelled:
            title = f"{title}\n{len(lines)} lines, one per {', '.join(others)}; colour: {others[0]}"
    else:
        labels = [", ".join(f"{k}={_format(c.params.get(k))}" for k in others) or str(c.index + 1) for c in done]
        ax.bar(range(len(done)), [c.metrics[metric] for c in done])
        ax.set_xticks(range(len(done)), labels, rotation=45, ha="right", fontsize=8)
        ax.set_xlabel(", ".join(others) or "case")
    ax.set_ylabel(_label(metric))
    ax.set_title(title, fontsize=10 if labelled else 9)
    ax.grid(True, alpha=0.3)
    if x is not None and labelled and ax.get_lines():
        ax.legend(fontsize=8, title=", ".join(others) if others else None, title_fontsize=8)
    fig.tight_layout()
    return fig


def _line_colours(cases, key, value_of_line, fig, ax) -> dict:
    """Colour of each line by its value of parameter ``key``: a colour bar for numbers, a legend
    entry per value (up to :data:`MAX_LABELLED_LINES` values) otherwise."""
    import matplotlib  # lazy: matplotlib only when plotting
    from matplotlib.lines import Line2D  # lazy: matplotlib only when plotting

    if _is_numeric(cases, key):
        values = [float(v) for v in value_of_line.values()]
        norm = matplotlib.colors.Normalize(min(values), max(values))
        cmap = matplotlib.colormaps["viridis"]
        bar = fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax)
        bar.set_label(key, fontsize=8)
        return {label: cmap(norm(float(v))) for label, v in value_of_line.items()}
    distinct = list(dict.fromkeys(_format(v) for v in value_of_line.values()))
    if len(distinct) <= 10:
        colour = {v: matplotlib.colormaps["tab10"](i) for i, v in enumerate(distinct)}
    else:
        colour = {v: matplotlib.colormaps["viridis"](i / (len(distinct) - 1)) for i, v in enumerate(distinct)}
    if len(distinct) <= MAX_LABELLED_LINES:
        ax.legend(handles=[Line2D([], [], color=colour[v], label=v) for v in distinct], fontsize=8, title=key,
                  title_fontsize=8)
    return {label: colour[_format(v)] for label, v in value_of_line.items()}


def _spec_of(path: Path) -> SweepSpec | None:
    with h5py.File(path, "r", locking=False) as f:        # as the store opens it (sweep/store.py)
        text = f.attrs.get("spec_toml")
    if not text:
        return None
    try:
        return parse_spec(str(text), path.name, check=False)
    except ValueError:  # spec written by another vehsim version
        return None


def write_summary(results, out_dir, spec: SweepSpec | None = None, x=None, group=None, metrics=None) -> list[Path]:
    """Write ``summary.txt``, ``summary.csv`` and one PNG per metric of a sweep into ``out_dir``.

    Parameters
    ----------
    results : str or Path
        Results file of :func:`vehsim.sweep.run_sweep`.
    out_dir : str or Path
        Folder (created).
    spec : SweepSpec, optional
        Restricts the summary to the spec's cases and gives ``[summary]`` defaults; by default
        the spec stored in the results file.
    x, group, metrics : optional
        Override the plotted parameter, the grouping parameter and the metrics.

    Returns
    -------
    list of Path
        Files written.
    """
    results = Path(results)
    cases = read_results(results)
    spec = spec or _spec_of(results)
    if spec is not None:
        keys = {c.key for c in spec.cases}
        cases = [c for c in cases if c.key in keys]
    if not cases:
        raise ValueError(f"{str(results)!r} holds no cases of this sweep yet; run it first")
    kind = spec.kind if spec else cases[0].kind
    name = spec.name if spec else results.stem
    varied, x, group, metrics = _choices(cases, kind, dict(spec.summary) if spec else {}, x, group, metrics)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    path = out_dir / "summary.txt"
    _atomic_write_text(path, summary_table(cases, metrics, varied))
    written.append(path)
    path = out_dir / "summary.csv"
    all_metrics = list(dict.fromkeys(m for c in cases for m in c.metrics))
    _atomic_write_text(path, _csv_text(cases, sorted({k for c in cases for k in c.params}), all_metrics))
    written.append(path)
    fixed = {k: v for k, v in (spec.base.items() if spec else []) if not k.startswith("operating.")}
    fixed_text = ", ".join(f"{k}={_format(v)}" for k, v in list(fixed.items())[:4])
    for metric in metrics:
        if not any(metric in c.metrics for c in cases):
            continue
        title = f"{name} ({kind} sweep): {metric}" + (f" vs {x}" if x else "") + (f"\n{fixed_text}" if fixed_text else "")
        fig = plot_metric(cases, metric, x, group, title)
        stem = f"{metric}_vs_{x.replace('.', '_')}" if x else metric
        path = out_dir / f"{stem}.png"
        save_figure(fig, path, dpi=120, close=True)
        written.append(path)
    return written
