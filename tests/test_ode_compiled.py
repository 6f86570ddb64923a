"""Reference tests of the engines' own integration loop (vehsim.vehicle.ode_compiled, issue 19).

The loop functions run here as Python (:func:`~vehsim.vehicle.ode_compiled.python_loop`, the very
source that is compiled next to the vehicle's right-hand side) on test problems with known
solutions, written for these tests:

* order of RODAS4: on ``y'' = -y`` with the step held by ``max_step`` (tolerances so loose that the
  error test never rejects), halving the step divides the error by ~2^4;
* Robertson's stiff chemistry (Hairer & Wanner II, Sec. IV.1) and Van der Pol at eps = 1e-6
  (ibid., IV.10 reference values), for BDF and RODAS4;
* output sampling on the dense output and the location of a terminal event (exact solutions).
"""

import numpy as np
import pytest

from vehsim.vehicle.ode_compiled import python_loop

#: Hairer & Wanner's reference values (Testset of IVP solvers): Robertson at t = 40 and Van der
#: Pol (eps = 1e-6, y0 = (2, -0.66)) at t = 2.
ROBERTSON_40 = np.array([0.7158270687193496, 9.185534764529594e-06, 0.2841637457458846])
VDP_2 = np.array([1.706167732170483, -0.8928097010247975])


def fd_jac(f):
    def jac(t, y, f0, P, J):
        n = y.size
        fp = np.empty(n)
        for j in range(n):
            yp = y.copy()
            h = 1e-7 * max(abs(y[j]), 1e-5)
            yp[j] += h
            f(t, yp, P, fp)
            J[:, j] = (fp - f0) / h
        return True
    return jac


def loop(f, events=None):
    def no_events(t, y, P, g):
        return True
    return python_loop(f, fd_jac(f), events or no_events)


def solve(method, f, y0, t1, t_out, rtol, atol, max_step=np.inf, events=None, directions=()):
    functions = loop(f, events)
    n = len(y0)
    Y = np.zeros((n, len(t_out)))
    y_event = np.zeros(n)
    info = np.zeros(8)
    functions[f"{method}_solve"](0.0, t1, np.array(y0, float), np.zeros(0), np.asarray(t_out, float), rtol, atol,
                                 min(max_step, t1), np.array(directions, float), Y, y_event, info)
    return Y, y_event, info


def oscillator(t, y, P, dy):
    dy[0] = y[1]
    dy[1] = -y[0]
    return True


def robertson(t, y, P, dy):
    dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2]
    dy[2] = 3e7 * y[1] ** 2
    dy[1] = -dy[0] - dy[2]
    return True


def van_der_pol(t, y, P, dy):
    dy[0] = y[1]
    dy[1] = ((1.0 - y[0] ** 2) * y[1] - y[0]) / 1e-6
    return True


def test_rodas4_is_fourth_order():
    errors = []
    for h in (0.2, 0.1, 0.05):
        Y, _, info = solve("rodas", oscillator, [1.0, 0.0], 4.0, [4.0], 1e3, 1e3, max_step=h)
        assert info[0] == 0 and info[5] == 0                 # reached the end, never rejected
        errors.append(np.hypot(Y[0, -1] - np.cos(4.0), Y[1, -1] + np.sin(4.0)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.6) & (orders < 4.6)), orders


@pytest.mark.parametrize("method", ["bdf", "rodas"])
def test_robertson_and_van_der_pol_against_hairer_wanner(method):
    Y, _, info = solve(method, robertson, [1.0, 0.0, 0.0], 40.0, [40.0], 1e-7, 1e-12)
    assert info[0] == 0
    assert np.all(np.abs(Y[:, -1] - ROBERTSON_40) <= 1e-5 * np.abs(ROBERTSON_40)), Y[:, -1]
    Y, _, info = solve(method, van_der_pol, [2.0, -0.66], 2.0, [2.0], 1e-7, 1e-7)
    assert info[0] == 0
    assert np.all(np.abs(Y[:, -1] - VDP_2) <= 1e-4 * np.abs(VDP_2)), Y[:, -1]


@pytest.mark.parametrize("method", ["bdf", "rodas"])
def test_output_samples_and_terminal_event(method):
    def decay(t, y, P, dy):
        dy[0] = -y[0]
        return True

    def below_quarter(t, y, P, g):
        g[0] = y[0] - 0.25
        return True

    t_out = np.linspace(0.0, 3.0, 61)
    Y, y_event, info = solve(method, decay, [1.0], 3.0, t_out, 1e-8, 1e-10, events=below_quarter, directions=[-1.0])
    t_event = np.log(4.0)                                    # exp(-t) = 1/4
    assert info[0] == 1 and info[7] == 0
    assert abs(info[6] - t_event) <= 1e-7 and abs(y_event[0] - 0.25) <= 1e-7
    kept = int(info[1])
    assert kept == np.sum(t_out <= t_event)                  # the samples up to the event, no more
    assert np.max(np.abs(Y[0, :kept] - np.exp(-t_out[:kept]))) <= 1e-7


def test_bdf_refuses_a_non_finite_first_jacobian():
    """The first Jacobian's finite flag is used: BDF stops at t0 with status -2 (no step taken) and
    the integration result says why."""
    def no_events(t, y, P, g):
        return True

    def bad_jac(t, y, f0, P, J):
        J[:] = np.nan
        return False

    functions = python_loop(oscillator, bad_jac, no_events)
    Y, info = np.zeros((2, 2)), np.zeros(8)
    functions["bdf_solve"](0.0, 1.0, np.array([1.0, 0.0]), np.zeros(0), np.array([0.0, 1.0]), 1e-6, 1e-9, 1.0,
                           np.zeros(0), Y, np.zeros(2), info)
    assert info[0] == -2 and info[4] == 0 and info[6] == 0.0
    from vehsim.vehicle.integrate import loop_result
    result = loop_result(info, np.array([0.0, 1.0]), Y, np.zeros(2), 0, None)
    assert not result.success and "non-finite Jacobian" in result.message


@pytest.mark.parametrize("method", ["bdf", "rodas"])
def test_nfev_counts_every_evaluation_the_jacobian_columns_included(method):
    """``info``'s nfev (``SimulationResult.nfev`` on the own loops) is every call of the right-hand
    side, a forward-difference Jacobian's ``n`` columns included, as the compiled Jacobian makes
    them (``benchmarks/common.rhs_evaluations`` adds nothing for these methods)."""
    calls = [0]

    def counted(t, y, P, dy):
        calls[0] += 1
        return robertson(t, y, P, dy)

    Y = np.zeros((3, 1))
    info = np.zeros(8)
    python_loop(counted, fd_jac(counted), lambda t, y, P, g: True)[f"{method}_solve"](
        0.0, 40.0, np.array([1.0, 0.0, 0.0]), np.zeros(0), np.array([40.0]), 1e-7, 1e-12, 40.0, np.zeros(0), Y,
        np.zeros(3), info)
    assert info[0] == 0 and info[3] >= 2                      # reached the end, Jacobians formed more than once
    assert int(info[2]) == calls[0], (info[2], calls[0])
