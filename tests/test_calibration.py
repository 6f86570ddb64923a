"""Issue 14 item 6: the calibration benchmark's generator is independent of vehsim and physically
sane, and on its tiny ensemble (one control, one strong effect) the diagnosis decides right.

The full calibration (confusion matrix, power against the oracle) is
``benchmarks/diagnosis_calibration.py``; here only what makes its numbers trustworthy.
"""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

from calibration import physics as P  # noqa: E402
from calibration import rig  # noqa: E402


def test_generator_does_not_use_vehsim():
    for path in (BENCH / "calibration").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                assert not any(n.split(".")[0] == "vehsim" for n in names), f"{path.name} imports vehsim"
    code = ("import sys; sys.path.insert(0, %r); from calibration import physics, rig, oracle; "
            "c = rig.Case('B', None, 0.0, 0); rig.make_case(c); "
            "print(any(m.split('.')[0] == 'vehsim' for m in sys.modules))" % str(BENCH))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def closed_form_x(sigma_x, Fz, mu, C):
    """Eq. (4.28) for pure longitudinal slip, written here: psi = C sigma / (3 mu)."""
    psi = np.minimum(np.abs(C * sigma_x) / (3 * mu), 1.0)
    return -np.sign(sigma_x) * mu * Fz * psi**2 * (3 - 2 * psi) - C * sigma_x * Fz * (1 - psi) ** 2


@pytest.mark.parametrize("pressure", ["parabolic", "flat"])
def test_numerical_brush_has_the_thesis_limits(pressure):
    mu, Cx, Cy = P.RUBBER_NORDIC
    brush = P.rubber_brush(pressure)
    Fz = 4000.0
    # slip stiffness at small slip: F = -C F_z sigma, whatever the pressure (no sliding yet)
    fx, _ = brush.forces(1e-4, 0.0, Fz)
    _, fy = brush.forces(0.0, 1e-4, Fz)
    assert fx == pytest.approx(-Cx * Fz * 1e-4, rel=2e-3)
    assert fy == pytest.approx(-Cy * Fz * 1e-4, rel=2e-3)
    # full sliding beyond the limit slip 3 mu / C (Eq. 4.25): |F| = mu F_z along the slip
    fx, fy = brush.forces(2.0 * 3 * mu / Cx, 0.05, Fz)
    assert np.hypot(fx, fy) == pytest.approx(mu * Fz, rel=1e-6)


def test_parabolic_brush_is_the_closed_form_and_flat_is_not():
    mu, Cx, _ = P.RUBBER_NORDIC
    sigma = np.linspace(-0.2, 0.2, 81)
    exact = closed_form_x(sigma, 4000.0, mu, Cx)
    parabolic, _ = P.rubber_brush("parabolic").forces(sigma, 0.0, 4000.0)
    flat, _ = P.rubber_brush("flat").forces(sigma, 0.0, 4000.0)
    assert np.max(np.abs(parabolic - exact)) < 1e-3 * mu * 4000.0
    assert np.max(np.abs(flat - exact)) > 5e-3 * mu * 4000.0      # the discrepancy ensemble B is real


def test_snow_brush_forms_after_the_void_fills():
    # bristles from H behind the leading edge: lumped stiffness C ((2a - H) / 2a)^2, Eq. (5.3)-(5.7)
    mu, Cx, _ = P.SNOW_NORDIC
    fx, _ = P.snow_brush().forces(1e-4, 0.0, 4000.0)
    ratio = (2 * P.HALF_LENGTH - P.VOID_DEPTH) / (2 * P.HALF_LENGTH)
    assert fx == pytest.approx(-Cx * ratio**2 * 4000.0 * 1e-4, rel=2e-3)


def test_snow_layer_is_physical():
    loads = np.array([500.0, 2000.0, 4000.0, 6000.0])
    h0 = P.sinkage(loads)
    assert np.all(np.diff(h0) > 0) and np.all(h0 < 0.025)
    assert P.support(h0) == pytest.approx(loads, rel=1e-6)          # vertical equilibrium, Eq. (5.8)-(5.9)
    Fb = P.snow_braking_magnitude(loads)
    assert np.all(np.diff(Fb) > 0) and np.all(Fb > 0) and np.all(Fb < 0.05 * loads)
    assert np.all(np.diff(P.bulldozing_per_slip(loads)) > 0)


def test_generator_snow_braking_is_the_hand_worked_eq_5_8_to_5_16(monkeypatch):
    """The generator's sinkage and step force on the linear snow sigma_c = 1e7 Pa/m * h that
    ``tests/test_effects.py`` works by hand: Fz = 3641.95 N sinks 12.0 mm, F_b = 73.81 N."""
    monkeypatch.setattr(P, "plate_sigma", lambda h: 1e7 * np.clip(np.asarray(h, float), 0.0, None))
    assert P.sinkage(3641.95)[0] == pytest.approx(0.012, rel=1e-4)      # midpoint rules of 200 nodes
    assert P.snow_braking_magnitude(3641.95)[0] == pytest.approx(73.81, rel=5e-4)


def test_generator_and_vehsim_snow_braking_differ_only_by_their_interpolation_of_fig_2_2():
    """Both implement Eq. (5.8)-(5.16) (docs/tires.md, "Snow braking written twice"): given vehsim's
    sigma_c(h) the generator's snow braking is vehsim's to 0.05 % at 1-6 kN. Both curves pass through
    the appendix's D7 readings at 11.5 and 16.5 mm (1.01075 and 2.2375 kgf/cm^2), which vehsim's PCHIP
    missed by +7.3 % before it took the void readings; between the readings they interpolate differently
    (log-log against PCHIP), and that alone is why they differ, by 2.3 % at 4 kN (60.65 against 59.27 N)."""
    from vehsim.snow import KGF_PER_CM2_IN_PA, get_snow
    from vehsim.tires import SnowBraking
    from vehsim.tires.kinematics import wheel_kinematics
    loads = np.array([1000.0, 2000.0, 4000.0, 6000.0])
    theirs = -SnowBraking(snow="D7", depth_m=0.025).forces(wheel_kinematics(0.0, 0.0, loads, 10.0))[0]
    d7 = get_snow("D7")
    own_curve = P.plate_sigma
    try:
        P.plate_sigma = lambda h: d7.penetration_resistance(np.clip(np.asarray(h, float), 0.0, 0.04))
        same_curve = P.snow_braking_magnitude(loads)
    finally:
        P.plate_sigma = own_curve
    assert np.abs(same_curve / theirs - 1).max() < 5e-4           # measured 2.2e-4 (1.9e-4 on the old curve)
    kgf = 98066.5
    assert P.plate_sigma(0.0115) / kgf == pytest.approx(1.01075, rel=1e-9)
    assert P.plate_sigma(0.0165) / kgf == pytest.approx(2.2375, rel=1e-9)
    assert d7.penetration_resistance(0.0115) / KGF_PER_CM2_IN_PA == pytest.approx(1.01075, rel=1e-9)
    assert d7.penetration_resistance(0.0165) / KGF_PER_CM2_IN_PA == pytest.approx(2.2375, rel=1e-9)
    ours = P.snow_braking_magnitude(loads)
    assert np.abs(ours / theirs - 1).max() < 0.03                # measured 1.4, 0.9, 2.3, 0.6 %


def _perturbed(rows, seed=1):
    rng = np.random.default_rng(seed)
    return {k: (v * (1 + 1e-9 * rng.standard_normal(v.shape)) if v.dtype.kind == "f" and k != "sweep" else v)
            for k, v in rows.items()}


def test_tiny_ensemble_control_and_strong_effect(tmp_path):
    """The strong snow braking (200 %, ~2 noise floors) is named with margin, the control is not."""
    from vehsim import diagnose, read_measurements

    verdicts = {}
    for case in (rig.Case("A", None, 0.0, 0, "double"), rig.Case("A", "snow_braking", 2.0, 0)):
        rows, info = rig.make_case(case)
        path = rig.write_rig_csv(tmp_path / f"{case.key}.csv", _perturbed(rows))
        verdicts[case.effect] = diagnose(read_measurements(path), base=info["base"], starts=2)
    strong = verdicts["snow_braking"]
    assert strong.missing_effect == "snow_braking"
    row = next(c for c in strong.candidates if c["effect"] == "snow_braking")
    assert row["explained_fraction"] > 0.8 and row["f_test_p"] < 1e-20          # thresholds 0.5, 2e-3
    control = verdicts[None]
    assert control.missing_effect is None
    assert max(c["cv_improvement"] for c in control.candidates) < 0.01              # threshold 0.02


def test_shared_summary_counts_bounds_and_resumes(tmp_path):
    """``calibration/summary.py`` (both calibration drivers): the Clopper-Pearson bound is the
    closed form for k = 0 (``1 - 0.05^(1/n)``: 0 of 12 -> 22.1 %), verdict classes and counts
    follow the verdicts, and the store keeps only results of the current fingerprint."""
    from calibration import summary as S
    assert S.upper95(0, 12) == pytest.approx(1 - 0.05 ** (1 / 12), rel=1e-9)
    assert S.upper95(3, 3) == 1.0 and S.upper95(0, 0) == 1.0
    cand = [{"effect": "snow_braking", "significant": True}]
    named = {"missing_effect": "snow_braking", "verdict": "missing effect: snow_braking", "candidates": cand}
    edge = {"missing_effect": None, "verdict": "Borderline: snow_braking may be missing", "candidates": cand}
    partly = {"missing_effect": None, "verdict": "no candidate explains the residual", "candidates": cand}
    none = {"missing_effect": None, "verdict": "nothing missing", "candidates": []}
    assert [S.classify(d) for d in (named, edge, partly, none)] == ["snow_braking", "borderline", "partly", "none"]

    def result(key, effect, d, stamp="a"):
        return {"key": key, "fingerprint": stamp, "ensemble": "A", "effect": effect, "base": "double",
                "seconds": {"diagnose": 1.0}, "vehsim": {**d, "class": S.classify(d)}}
    rs = [result("c0", None, none), result("c1", None, named), result("e0", "snow_braking", named),
          result("e1", "snow_braking", edge), result("e2", "digging", partly)]
    s = S.ensemble_summary(rs, ["control-double", "snow_braking", "digging"], ("none", "partly", "borderline",
                                                                                "snow_braking"))
    assert (s["controls"], s["false_positives"], s["borderline"], s["cases"]) == (2, 1, 1, 5)
    assert s["confusion"]["control-double"] == {"none": 1, "partly": 0, "borderline": 0, "snow_braking": 1}
    assert s["confusion"]["snow_braking"]["borderline"] == 1 and s["confusion"]["digging"]["partly"] == 1
    for r in rs[:2]:
        S.store_result(tmp_path, r)
    S.store_result(tmp_path, result("old", None, none, stamp="b"))
    (tmp_path / "results" / "torn.json").write_text("{")          # a torn file is skipped, not fatal
    assert sorted(S.load_results(tmp_path, "a")) == ["c0", "c1"]
    assert sorted(S.load_results(tmp_path)) == ["c0", "c1", "old"]
