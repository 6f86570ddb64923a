"""``diagnose --discover`` (issue 18 items 2, 3, 5): the law no candidate has, found, written and reused.

Every rig file is written by tests/discovery_rig.py, a brush of its own (not vehsim's kernels), with a
hidden law outside the candidate list (the diagnosis runs with no candidates at all, so neither the
load candidates nor speed_friction.py can answer). One discovery per truth (module scope).
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from discovery_rig import write_rig_file

from vehsim.analysis.diagnosis import diagnose
from vehsim.cli import main
from vehsim.measurements.io import read_measurements

POINTS = 15
FOLDS = 3
NOISE_N = 30.0   # the noise the rig files are drawn with (discovery_rig.write_rig_file)
#: hidden law -> (the condition the law must depend on, its coefficient, the truth, tolerance); None: inexact form
TRUTHS = {
    "mu_sliding_speed": ("sliding_speed", "mu_k1", -0.04, 0.004),
    "mu_load": ("load", "mu_k1", -0.25, 0.03),
    "C_depth": ("snow_depth", "C_k1", 0.4, 0.06),
    "force_at_sliding": ("slip", "amplitude", 0.06, 0.012),
    "mu_exp_speed": ("sliding_speed", None, None, None),      # exp(-v_s / 3 m/s): not in the library
    "C_load_power": ("load", None, None, None),               # (Fz / 4 kN)^-0.3: not in the library
}


def _read(tmp_path_factory, law, seed, **design):
    folder = tmp_path_factory.mktemp(f"rig_{law}_{seed}")
    return read_measurements(write_rig_file(folder / "rig.csv", law, seed=seed, points=POINTS, **design)), folder


@pytest.fixture(scope="module", params=list(TRUTHS))
def found(request, tmp_path_factory):
    law = request.param
    data, folder = _read(tmp_path_factory, law, seed=3)
    result = diagnose(data, "double", candidates=[], starts=2, folds=FOLDS, discover=True, effect_dir=folder / "effects")
    return law, result


def test_discover_names_a_law_of_the_right_condition(found):
    law, result = found
    variable, coefficient, truth, tolerance = TRUTHS[law]
    assert result.discovered, result.discovery.verdict
    best = result.discovered[0]
    floor, base_cv = result.noise_floor_N, result.base_cv_rmse_N
    print(f"{law}: {best['law']}; CV {base_cv:.1f} -> {best['cv_rmse_N']:.1f} N, floor {floor:.1f} N "
          f"(ratio {best['cv_over_floor']:.3f}; {best['cv_rmse_N'] / NOISE_N:.3f} of the true noise), {result.discovery.laws_tried} laws, "
          f"{result.discovery.seconds['total']:.1f} s")
    assert variable in best["depends_on"]
    assert best["significant"] and best["plausibility"] == "yes"
    assert best["cv_rmse_N"] < base_cv / 1.1
    limit = float(next(d for d in result.discovery.judgement.decisions
                       if d["effect"] == best["effect"] and d["name"] == "block_t")["threshold"])
    assert best["cv_block_t"] > 1.2 * limit                 # the decision holds with margin
    if coefficient is not None:                              # exact forms: to the noise, the truth recovered
        assert best["cv_rmse_N"] < 1.3 * floor and best["cv_rmse_N"] < 1.3 * NOISE_N
        value = best["params"][f"{best['effect']}.{coefficient}"]
        assert value == pytest.approx(truth, abs=tolerance)
    else:                                                    # inexact forms: close (the figure is reported)
        assert best["cv_rmse_N"] < 1.5 * floor and best["cv_rmse_N"] < 1.5 * NOISE_N
    if law == "force_at_sliding":
        assert "step_rubber_snow" in best["effect"]          # the step at the rubber's limit slip


def test_the_written_effect_is_named_on_a_fresh_draw(found, tmp_path_factory):
    law, result = found
    best = result.discovered[0]
    path = Path(best["effect_file"])
    assert path.is_file() and f"class {best['effect_class']}(KernelEffect)" in path.read_text()
    fresh, _ = _read(tmp_path_factory, law, seed=103)
    again = diagnose(fresh, "double", candidates=[], starts=2, folds=FOLDS, effects=[f"{path}:{best['effect_class']}"])
    assert again.missing_effect == best["effect"], again.verdict


@pytest.mark.parametrize("design", [{}, {"noise_N": 60.0}, {"speeds": (8.33,)}, {"depths": (0.025,)},
                                    {"tests": ("longitudinal",)}],
                         ids=["plain", "noisy", "one_speed", "one_depth", "longitudinal_only"])
def test_controls_get_nothing(design, tmp_path_factory):
    data, folder = _read(tmp_path_factory, None, seed=40 + len(str(design)), **design)
    result = diagnose(data, "double", candidates=[], starts=2, folds=FOLDS, discover=True, effect_dir=folder)
    assert result.discovered == [], result.discovery.verdict
    d = result.discovery
    best_p = min(s["p"] for s in d.screened)
    limit = 0.01 / d.laws_tried
    # nothing passes the screen, with margin (the screen's p at least 3x its limit), or nothing is confirmed
    assert best_p > 3 * limit or not any(f["significant"] for f in d.finalists)
    assert not list(folder.glob("discovered_*.py"))


def test_cli_discover_json_figure_and_compiled_sine_steer(tmp_path, capsys):
    rig = write_rig_file(tmp_path / "load.csv", "mu_load", seed=8, points=POINTS)
    figure = tmp_path / "residual.png"
    assert main(["diagnose", str(rig), "--base", "double", "--candidates", "offset", "--discover", "--json",
                 "--starts", "2", "--folds", "3", "--effect-dir", str(tmp_path / "out"), "--plot", str(figure), "--quiet"]) == 0
    report = json.loads(capsys.readouterr().out)
    best = report["discovered"][0]
    assert {"law", "depends_on", "params", "stderr", "cv_rmse_N", "effect_file", "effect_class"} <= set(best)
    assert best["depends_on"] == ["load"] and best["law"].startswith("rubber_snow.mu = ")
    assert figure.stat().st_size > 10_000
    spec = f"{best['effect_file']}:{best['effect_class']}"
    assert main(["sine-steer", "--model", "double", "--duration", "10", "--load-transfer", "--json",
                 "--effect", spec]) == 0
    run = json.loads(capsys.readouterr().out)
    assert run["engine"] == "numba" and run["success"] and run["tire"] == f"double[rubber_snow->{best['effect']}]"


def test_a_law_at_zero_coefficient_is_the_base_brush_exactly():
    from vehsim.analysis.candidates import Condition
    from vehsim.analysis.discovery import Context, Law, law_candidate
    from vehsim.tires import make_tire
    base = make_tire("double")
    brushes = {e.name: e for e in base.effects}
    ranges = {"load": 0.5, "sliding_speed": 10.0, "snow_depth": 0.4}
    ctx = Context(brushes, {}, ranges, (0.025,), [Condition()])
    s, a = np.meshgrid(np.linspace(-0.9, 0.9, 19), np.deg2rad(np.linspace(-12, 12, 7)))
    for brush in brushes:
        for law in (Law("brush", brush, (("mu", "load", "linear"), ("C", "snow_depth", "quadratic"))),
                    Law("brush", brush, (("mu", "sliding_speed", "rational"),))):
            cand, _ = law_candidate(law, ctx)
            tire = base.with_effect(cand.effect(Condition(depth_m=0.01)))
            assert np.array_equal(np.array(tire.forces(s, a, 3000.0, 8.33)), np.array(base.forces(s, a, 3000.0, 8.33)))
    force, _ = law_candidate(Law("force", "rubber_snow", shape="step"), ctx, {"amplitude": 0.05})
    tire = base.with_effect(force.effect(Condition()))
    fx, _ = np.array(tire.forces(-1.0, 0.0, 4000.0, 8.33)) - np.array(base.forces(-1.0, 0.0, 4000.0, 8.33))
    assert float(fx) == pytest.approx(-0.05 * 4000.0, rel=1e-6)          # full sliding: the whole step


def test_digging_takes_the_rubber_values_from_the_law_that_replaces_rubber_snow():
    from vehsim.tires import make_tire
    from vehsim.tires.brush import BrushParams
    from vehsim.tires.effects import Digging
    from vehsim.tires.load_sensitivity import load_sensitive
    from vehsim.tires.models import rubber_snow
    brush = rubber_snow()
    brush = brush.replace(mu_kinetic=0.4)
    tire = make_tire("multi").with_effect(load_sensitive(brush, mu_load=-0.2))
    digging = next(e for e in tire.effects if isinstance(e, Digging))
    assert digging.mu == pytest.approx(0.4) and isinstance(brush.params, BrushParams)
    assert digging.limit_slip_x == pytest.approx(3 * 0.4 / brush.params.stiffness_x_per_load)


def test_confirmation_separates_look_alikes_as_the_candidates_do(monkeypatch):
    """Discovery's confirmation tells two finalists apart with the candidates' separation statistic:
    the held-out gain t over blocks of the best's residual correlation length within sweeps, with
    its own critical value (``signature_separator(..., sweeps)``), not the t over the plain folds'
    blocks. Two built-in candidates stand in for the finalists
    (the search is replaced by one that confirms them), on a file where both are significant; the
    separation figures must be those of the candidates' own judgement."""
    import vehsim.analysis.discovery as discovery
    from types import SimpleNamespace

    from vehsim.analysis.candidates import get_candidates
    from vehsim.analysis.synthetic import make_synthetic

    data = make_synthetic("double", "snow_braking", tests=("longitudinal",), loads_N=(2000.0, 4000.0, 6000.0),
                          n_per_sweep=60, seed=4)
    names = ["snow_braking", "offset"]
    own = diagnose(data, "double", candidates=names, starts=1, folds=FOLDS)
    seen = {}

    def search(data, base_builder, base_fit, *, confirm, alpha, **kw):
        seen["rows"], _, seen["judgement"] = confirm(get_candidates(names, ()), alpha, 1.0)
        return SimpleNamespace(discovered=[])

    monkeypatch.setattr(discovery, "discover", search)
    diagnose(data, "double", candidates=[], starts=1, folds=FOLDS, discover=True)
    assert len(own.separation) == 1 and own.separation[0]["block_t"] != 0.0
    confirmed = seen["judgement"].separation
    assert [e["effects"] for e in confirmed] == [e["effects"] for e in own.separation]
    assert confirmed[0]["block_t"] == pytest.approx(own.separation[0]["block_t"], rel=1e-9)
    assert confirmed[0]["outcome"] == own.separation[0]["outcome"]
