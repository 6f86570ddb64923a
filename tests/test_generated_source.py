"""The generated compiled right-hand side has no physics of its own (issue 15, item 2).

It may unpack states (index arithmetic inside ``y[...]``), sum per-wheel law results (``+=``) and
call laws, kernels and records; any other arithmetic would be a formula the numpy path does not
share. The source is generated for cases that switch on every template branch.
"""

import ast

import pytest

from vehsim.maneuvers import make_maneuver
from vehsim.tires import make_tire
from vehsim.vehicle import VehicleParams, laws
from vehsim.vehicle import compiled as cveh
from vehsim.vehicle.road import SnowPatchRoad, Snow, resolve_road
from vehsim.vehicle.two_track import TwoTrackSystem

CASES = {
    "sine steer, relaxation, load transfer, drag": (
        make_maneuver("sine-steer"), VehicleParams(load_transfer=True, relaxation_length_m=0.3, drag_area_m2=0.7),
        None),
    "slip-controlled brake on a snow patch": (
        make_maneuver("brake", brake_start_s=0.1), VehicleParams(relaxation_length_m=0.25),
        SnowPatchRoad(Snow("D0", 0.04), x_start_m=5.0, x_end_m=25.0)),
    "double lane change (steer controller)": (make_maneuver("double-lane-change"), VehicleParams(), None),
}
#: Calls that are structure, not physics.
STRUCTURE = {"range", "np.isfinite", "np.empty", "y.copy", "BodyState", "point_kinematics", "rhs_jit"}


def generated(maneuver, vehicle, road):
    resolved = resolve_road(road, make_tire("multi"))
    system = TwoTrackSystem(vehicle, resolved, maneuver.prepare(vehicle, resolved))
    reason, packed = cveh._pack(system)
    assert reason is None, reason
    return packed[0], packed[1]


def _name(node):
    return ast.unparse(node)


def formulas(source, bindings) -> list[str]:
    """Every piece of arithmetic outside index expressions and ``+=`` sums, and every call of
    something that is not a law, a bound kernel or record, or structure."""
    allowed_calls = set(laws.__all__) | set(bindings) | STRUCTURE
    tree = ast.parse(source)
    functions = {f.name for f in tree.body if isinstance(f, ast.FunctionDef)}
    found = []

    def visit(node, in_index=False):
        if isinstance(node, ast.Subscript):
            visit(node.value, in_index)
            visit(node.slice, True)
            return
        if isinstance(node, ast.AugAssign):
            if not isinstance(node.op, ast.Add):
                found.append(ast.unparse(node))
            visit(node.value, in_index)
            return
        if isinstance(node, (ast.BinOp, ast.UnaryOp)) and not in_index:
            if not (isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not)):
                found.append(ast.unparse(node))
        if isinstance(node, ast.Call):
            name = _name(node.func)
            if name not in allowed_calls and name not in functions:
                found.append(f"call of {name}")
        for child in ast.iter_child_nodes(node):
            visit(child, in_index)

    for function in tree.body:
        if isinstance(function, ast.FunctionDef) and function.name not in NUMERICS:
            for statement in function.body:
                visit(statement)
    return found


#: Functions of the generated module that are numerics, not the model: none since the integration
#: loop is compiled once for all models (vehsim.vehicle.ode_compiled, the model's functions its
#: arguments) and the events call the manoeuvres' own event laws (issue 19).
NUMERICS = set()


@pytest.mark.parametrize("case", list(CASES))
def test_the_generated_source_calls_laws_only(case):
    source, bindings = generated(*CASES[case])
    assert formulas(source, bindings) == []


def test_the_check_finds_a_formula_written_into_the_template():
    source, bindings = generated(*CASES["sine steer, relaxation, load transfer, drag"])
    for original, edited in (("Fz = V.Fz[i]\n", "Fz = 1.01 * V.Fz[i]\n"),
                             ("Mz += yaw_moment_law", "Mz -= yaw_moment_law"),
                             ("vx_tire = tire_speed_law(vxw)", "vx_tire = max(vxw, 0.0)")):
        assert original in source
        assert formulas(source.replace(original, edited), bindings), edited
