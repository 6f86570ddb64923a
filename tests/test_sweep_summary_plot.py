"""The summary figure of a sweep stays readable when a grid has many lines (``plot_metric``)."""

import itertools

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from vehsim.sweep.store import StoredCase  # noqa: E402
from vehsim.sweep.summary import MAX_LABELLED_LINES, plot_metric  # noqa: E402


def _cases(speeds, frequencies, amplitudes=(1.0, 2.0, 3.0, 4.0)):
    """Cases of a grid written here (not by a sweep): metric = amplitude x speed (x 1 for a named speed)."""
    out = []
    for i, (a, v, f) in enumerate(itertools.product(amplitudes, speeds, frequencies)):
        out.append(StoredCase(key=f"k{i}", index=i, kind="maneuver", status="done",
                              params={"maneuver.amplitude_deg": a, "maneuver.speed_kmh": v, "snow.type": f},
                              metrics={"peak_yaw_rate_radps": a * (v if isinstance(v, float) else 1.0)}))
    return out


def _points(ax):
    return sum(len(line.get_xdata()) for line in ax.get_lines())


def test_few_lines_keep_one_legend_entry_each():
    cases = _cases((30.0, 50.0), ("D7", "D9"))                     # 4 lines
    fig = plot_metric(cases, "peak_yaw_rate_radps", "maneuver.amplitude_deg", None, "t")
    ax = fig.axes[0]
    assert len(ax.get_lines()) == 4 and len(ax.get_legend().get_texts()) == 4
    assert _points(ax) == len(cases)
    plt.close(fig)


def test_many_lines_with_a_numeric_group_get_a_colour_bar_not_a_legend():
    speeds = tuple(float(v) for v in range(20, 81, 5))                 # 13 speeds x 3 snows = 39 lines
    cases = _cases(speeds, ("D5", "D7", "D9"))
    assert 3 * len(speeds) > MAX_LABELLED_LINES
    fig = plot_metric(cases, "peak_yaw_rate_radps", "maneuver.amplitude_deg", "maneuver.speed_kmh", "t")
    ax = fig.axes[0]
    assert len(ax.get_lines()) == 39 and ax.get_legend() is None
    assert len(fig.axes) == 2 and fig.axes[1].get_ylabel() == "maneuver.speed_kmh"      # the colour bar
    assert _points(ax) == len(cases)                                   # every case is on a line
    colours = {tuple(line.get_color()) for line in ax.get_lines()}
    assert len(colours) == len(speeds)                                 # one colour per speed
    assert "39 lines" in ax.get_title()
    plt.close(fig)


@pytest.mark.parametrize("snows, entries", [(("D5", "D7", "D9"), 3), (tuple(f"S{i}" for i in range(14)), 0)])
def test_many_lines_with_a_named_group_get_one_entry_per_value(snows, entries):
    cases = _cases(tuple(float(v) for v in range(20, 81, 10)), snows)          # 7 speeds x snows lines
    fig = plot_metric(cases, "peak_yaw_rate_radps", "maneuver.amplitude_deg", "snow.type", "t")
    ax = fig.axes[0]
    assert len(ax.get_lines()) == 7 * len(snows) > MAX_LABELLED_LINES
    legend = ax.get_legend()
    if entries:
        assert [t.get_text() for t in legend.get_texts()] == list(snows)
    else:
        assert legend is None                                          # 14 values: colours only
    assert len({tuple(line.get_color()) for line in ax.get_lines()}) == len(snows)
    assert _points(ax) == len(cases)
    plt.close(fig)
