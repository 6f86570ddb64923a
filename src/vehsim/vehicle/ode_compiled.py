r"""The integration loop of the compiled engine: RODAS4 with step control, dense output and events.

Method
------
RODAS4 (Hairer & Wanner, *Solving Ordinary Differential Equations II*, 2nd ed., 1996, Sec. IV.7,
Table 7.2 and the code ``rodas.f``): a 6-stage Rosenbrock method of order 4 with an embedded
order-3 solution, L-stable and stiffly accurate, with a continuous (order-3) extension. Per step,
with ``J = df/dy`` and ``f_t = df/dt`` at ``(t, y)`` and ``E = I / (gamma h) - J``::

    E k_i = f(t + c_i h, y + sum_j a_ij k_j) + sum_j (C_ij / h) k_j + d_i h f_t,   i = 1..6
    y(t + h) = y + sum_j a_6j k_j + k_6,   error estimate k_6,
    y(t + theta h) = (1 - theta) y + theta (y(t + h) + (1 - theta) (q_1 + theta q_2)),  q = H k.

Step control as ``rodas.f``: the RMS of ``k_6 / (atol + rtol max(|y|, |y_new|))``, new step
``h / max(1/6, min(5, err^(1/4) / 0.9))`` with Gustafsson's predictive controller after an accepted
step, never above ``max_step`` (the manoeuvre's input time scale). ``J`` is the forward difference
of the right-hand side (:func:`_fd_jacobian`, the engines' rule :func:`~vehsim.vehicle.laws.fd_step_law`),
``f_t`` a forward difference in time over ``sqrt(eps) max(|t|, 1)`` (one evaluation).

Why this method (measured on the 10 s multi sine steer and the slip-controlled stop from 50 km/h,
``docs/performance.md``): the wheel-spin modes make the model stiff (Jacobian eigenvalues down to
-350 1/s while rolling, -1.2e4 1/s near standstill), so an explicit method is stability bound:
Dormand-Prince 5(4) needs ~6,300 evaluations for the sine steer whatever the tolerance and
730,000 for the stop; RODAS4 takes a few hundred steps on both, has a dense output for the
output samples and event location, and needs no Newton iteration (no convergence test that flips
with the last bit of a parameter).

Compilation
-----------
The functions here are plain Python over scalars and 1-D/2-D float arrays. Each loop takes the
model's two functions as its first arguments: ``rhs_jit(t, y, P, dy) -> finite`` and
``events_jit(t, y, P, g) -> True`` (the ``ros2_grid`` loops and the two evaluations
:func:`jacobian_at` and :func:`samples_at` only ``rhs_jit``); the Jacobian is
:func:`_fd_jacobian` of ``rhs_jit``. :func:`compiled_loop` compiles a loop once for every model,
those two typed as numba first-class functions (:func:`function_types`), into numba's on-disk
cache: a new model structure (another tire effect, manoeuvre or road) compiles only its generated
right-hand side and events (:mod:`vehsim.vehicle.compiled`), and a run compiles (or loads) only
the loop it calls. Measured (``benchmarks/compile_cost.py``, CPU seconds, cold caches): before,
each structure compiled every loop it used again (BDF 8-10 s, RODAS4 4.7 s, their batches 9.1 and
6.4 s, ROS2 1.8 s and its batch 4.4 s); now a second structure's first BDF run costs 1 ms on top of
its right-hand side. Until round 11 each structure also compiled a Jacobian and a sample loop of
its own, each of which linked (and so compiled again) the whole right-hand side: 0.4 and 0.3 s of
its ~1.9 s (docs/performance.md). The numpy engine runs the very same functions as Python on
:class:`~vehsim.vehicle.two_track.TwoTrackSystem` (:func:`python_loop`), so both engines take the
same steps up to rounding.

Results (``info`` of :func:`rodas_solve`): ``[status, samples written, nfev, njev, steps, rejected,
t reached, event index or -1]``; status 0 reached the end, 1 stopped at a terminal event (its state
in ``y_event``), -1 step size underflow (a non-finite derivative that smaller steps do not cure),
-2 (BDF) a non-finite Jacobian at the start.
"""

from __future__ import annotations

import functools
import inspect
from types import FunctionType as _PythonFunction

import numpy as np

from .laws import fd_quotient_law, fd_step_law

__all__ = ["rodas_solve", "rodas_batch", "loop_source", "python_loop", "INFO_FIELDS", "GAMMA"]

#: Meaning of the entries of ``info``.
INFO_FIELDS = ("status", "samples", "nfev", "njev", "steps", "rejected", "t_reached", "event")
#: RODAS4's gamma.
GAMMA = 0.25
#: The batch loops' parallel range: ``numba.prange`` once :func:`compiled_loop` compiles (numba is
#: imported only then), ``range`` for Python.
prange = range


def _fd_jacobian(rhs_jit, t, y, f0, P, J):
    """``J``, the forward-difference Jacobian of ``rhs_jit`` at ``(t, y)``, ``f0`` its derivative
    there: column ``j`` from ``y`` with ``y_j`` stepped (:func:`~vehsim.vehicle.laws.fd_step_law`,
    :func:`~vehsim.vehicle.laws.fd_quotient_law`, the numpy engine's rule). One function for
    every model, the right-hand side an argument: a model structure compiles only its right-hand
    side (a Jacobian of its own linked, and so compiled, the whole right-hand side again).
    Returns whether every evaluation was finite."""
    n = y.shape[0]
    yp = y.copy()
    fp = np.empty(n)
    ok = True
    for j in range(n):
        yp[j], h = fd_step_law(y[j])
        ok = rhs_jit(t, yp, P, fp) and ok
        for k in range(n):
            J[k, j] = fd_quotient_law(fp[k], f0[k], h)
        yp[j] = y[j]
    return ok


def _lu_factor(A, piv):
    """In-place LU with partial pivoting of the small dense ``A``; False if singular."""
    n = A.shape[0]
    for k in range(n):
        p = k
        best = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > best:
                best = abs(A[i, k])
                p = i
        piv[k] = p
        if best == 0.0 or not np.isfinite(best):
            return False
        if p != k:
            for j in range(n):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            A[i, k] *= inv
            m = A[i, k]
            if m != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= m * A[k, j]
    return True


def _lu_solve(A, piv, b):
    """Solve in place with the factors of :func:`_lu_factor`."""
    n = A.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(1, n):
        s = b[i]
        for j in range(i):
            s -= A[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= A[i, j] * b[j]
        b[i] = s / A[i, i]


def _dense(y0, y1, q1, q2, theta, out):
    """RODAS4's continuous extension at ``t + theta h`` into ``out``."""
    s1 = 1.0 - theta
    for i in range(y0.shape[0]):
        out[i] = y0[i] * s1 + theta * (y1[i] + s1 * (q1[i] + theta * q2[i]))


def _event_arrays(ne, n):
    """Work arrays of the event location: the values at the step's start, end and a trial point,
    the Illinois bracket (:func:`_bracket`) and the state at the trial point."""
    return np.zeros(ne), np.zeros(ne), np.zeros(ne), np.zeros(5), np.empty(n)


def _start(rhs_jit, events_jit, t0, y, P, t_out, Yout, f, g, info):
    """The start of a run: the output samples at ``t0`` (``Yout[:, k] = y`` for ``t_out[k] <= t0``),
    the events' values there into ``g`` and the first derivative into ``f``; returns the samples
    written, or -1 with the failure in ``info`` (status -1, one evaluation) if the derivative is
    not finite."""
    n = y.shape[0]
    k_out = 0
    while k_out < t_out.shape[0] and t_out[k_out] <= t0:
        for i in range(n):
            Yout[i, k_out] = y[i]
        k_out += 1
    if g.shape[0] > 0:
        events_jit(t0, y, P, g)
    if not rhs_jit(t0, y, P, f):
        _finish(info, -1, k_out, 1, 0, 0, 0, t0, -1)
        return -1
    return k_out


def _finish(info, status, k_out, nfev, njev, steps, rejected, t, event):
    """Fill ``info`` as :data:`INFO_FIELDS`."""
    info[0] = status
    info[1] = k_out
    info[2] = nfev
    info[3] = njev
    info[4] = steps
    info[5] = rejected
    info[6] = t
    info[7] = event


def _crossed(ga, gb, direction):
    """Whether an event's value went from ``ga`` to ``gb`` through zero in its ``direction``
    (-1 falling, +1 rising, 0 either)."""
    up = ga < 0.0 and gb >= 0.0
    down = ga > 0.0 and gb <= 0.0
    return (direction > 0.0 and up) or (direction < 0.0 and down) or (direction == 0.0 and (up or down))


def _bracket(bracket, a, b, ga, gb):
    """Start the Illinois iteration on ``[a, b]`` with event values ``ga``, ``gb`` of opposite sign:
    ``bracket = [a, b, g(a), g(b), side of the last update (0, -1: a, +1: b)]``."""
    bracket[0] = a
    bracket[1] = b
    bracket[2] = ga
    bracket[3] = gb
    bracket[4] = 0.0


def _illinois_point(bracket):
    """The next trial point: the secant through the bracket's ends, its middle if outside it."""
    a = bracket[0]
    b = bracket[1]
    ga = bracket[2]
    gb = bracket[3]
    x = b - gb * (b - a) / (gb - ga)
    if not (x > a and x < b):
        x = 0.5 * (a + b)
    return x


def _illinois_update(bracket, x, gx, scale, tol):
    """Replace the bracket's end on ``gx``'s side by ``x`` (halving the other end's value when the
    same side moves twice: the Illinois method); True when the bracket is shorter than ``tol`` (in
    units of ``scale`` times the bracket variable) or ``gx`` is zero."""
    if (gx > 0.0) == (bracket[2] > 0.0):
        bracket[0] = x
        bracket[2] = gx
        if bracket[4] == -1.0:
            bracket[3] *= 0.5
        bracket[4] = -1.0
    else:
        bracket[1] = x
        bracket[3] = gx
        if bracket[4] == 1.0:
            bracket[2] *= 0.5
        bracket[4] = 1.0
    return (bracket[1] - bracket[0]) * scale <= tol or gx == 0.0


def rodas_solve(rhs_jit, events_jit, t0, t1, y0, P, t_out, rtol, atol, max_step, directions, Yout, y_event,
                info):
    """Integrate ``rhs_jit`` from ``t0`` to ``t1`` with RODAS4 (module docstring).

    Parameters
    ----------
    t0, t1 : float
        Start and end time [s].
    y0 : ndarray (n,)
        Initial state.
    P : ndarray
        The right-hand side's parameter buffer.
    t_out : ndarray (m,)
        Increasing output times within ``[t0, t1]``; ``Yout[:, k]`` receives the state there.
    rtol, atol, max_step : float
    directions : ndarray (n_events,)
        Direction of each terminal event of ``events_jit`` (-1: falling through zero, +1 rising,
        0 either); the run stops at the first one found.
    Yout : ndarray (n, m)
    y_event : ndarray (n,)
        The state at the terminal event, if one fired.
    info : ndarray (8,)
        Filled as :data:`INFO_FIELDS`.
    """
    # RODAS4 (Hairer & Wanner 1996, rodas.f)
    a21 = 1.544
    a31 = 0.9466785280815826
    a32 = 0.2557011698983284
    a41 = 3.314825187068521
    a42 = 2.896124015972201
    a43 = 0.9986419139977817
    a51 = 1.221224509226641
    a52 = 6.019134481288629
    a53 = 12.53708332932087
    a54 = -0.687886036105895
    c21 = -5.6688
    c31 = -2.430093356833875
    c32 = -0.2063599157091915
    c41 = -0.1073529058151375
    c42 = -9.594562251023355
    c43 = -20.47028614809616
    c51 = 7.496443313967647
    c52 = -10.24680431464352
    c53 = -33.99990352819905
    c54 = 11.7089089320616
    c61 = 8.083246795921522
    c62 = -7.981132988064893
    c63 = -31.52159432874371
    c64 = 16.31930543123136
    c65 = -6.058818238834054
    cc2 = 0.386
    cc3 = 0.21
    cc4 = 0.63
    d1 = 0.25
    d2 = -0.1043
    d3 = 0.1035
    d4 = -0.0362
    h11 = 10.12623508344586
    h12 = -7.487995877610167
    h13 = -34.80091861555747
    h14 = -7.992771707568823
    h15 = 1.025137723295662
    h21 = -0.6762803392801253
    h22 = 6.087714651680015
    h23 = 16.43084320892478
    h24 = 24.76722511418386
    h25 = -6.594389125716872
    gamma = 0.25

    n = y0.shape[0]
    m = t_out.shape[0]
    ne = directions.shape[0]
    y = y0.copy()
    ynew = np.empty(n)
    u = np.empty(n)
    f0 = np.empty(n)
    fu = np.empty(n)
    ft = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    q1 = np.empty(n)
    q2 = np.empty(n)
    J = np.empty((n, n))
    E = np.empty((n, n))
    piv = np.zeros(n, np.int64)
    g0, g1, gm, bracket, ym = _event_arrays(ne, n)
    k_out = _start(rhs_jit, events_jit, t0, y, P, t_out, Yout, f0, g0, info)
    if k_out < 0:
        return
    nfev = 1
    njev = steps = rejected = status = 0
    event = -1
    t = t0
    # initial step (Hairer & Wanner I, II.4): h = 0.01 |y|/|f| in the error norm, bounded
    d0 = 0.0
    df = 0.0
    for i in range(n):
        sk = atol + rtol * abs(y[i])
        d0 += (y[i] / sk) ** 2
        df += (f0[i] / sk) ** 2
    d0 = np.sqrt(d0 / n)
    df = np.sqrt(df / n)
    h = 1e-6 if (d0 < 1e-5 or df < 1e-5) else 0.01 * d0 / df
    h = min(h, max_step, t1 - t0)
    h = max(h, 1e-10)
    hacc = h
    erracc = 1e-2
    first = True
    reject = False
    eps_t = 1.4901161193847656e-08           # sqrt(eps)
    while t < t1:
        if t + h >= t1 - 1e-12 * max(abs(t1), 1.0):
            h = t1 - t
        if h < 1e-14 * max(abs(t), 1.0):
            status = -1
            break
        if not reject or first:
            # Jacobian and time derivative at (t, y) (kept through rejected steps: Rosenbrock
            # methods need the exact Jacobian of the step's start for their order; measured:
            # keeping it over 3 accepted steps doubled the evaluations of the sine steer)
            okj = _fd_jacobian(rhs_jit, t, y, f0, P, J)
            nfev += n
            njev += 1
            dt = eps_t * max(abs(t), 1.0)
            okt = rhs_jit(t + dt, y, P, ft)
            nfev += 1
            for i in range(n):
                ft[i] = (ft[i] - f0[i]) / dt
            if not (okj and okt):
                status = -1
                break
            first = False
        fac = 1.0 / (h * gamma)
        for i in range(n):
            for j in range(n):
                E[i, j] = -J[i, j]
            E[i, i] += fac
        good = _lu_factor(E, piv)
        if good:
            # stage 1
            for i in range(n):
                k1[i] = f0[i] + h * d1 * ft[i]
            _lu_solve(E, piv, k1)
            # stage 2
            for i in range(n):
                u[i] = y[i] + a21 * k1[i]
            good = rhs_jit(t + cc2 * h, u, P, fu) and good
            for i in range(n):
                k2[i] = fu[i] + h * d2 * ft[i] + c21 * k1[i] / h
            _lu_solve(E, piv, k2)
            # stage 3
            for i in range(n):
                u[i] = y[i] + a31 * k1[i] + a32 * k2[i]
            good = rhs_jit(t + cc3 * h, u, P, fu) and good
            for i in range(n):
                k3[i] = fu[i] + h * d3 * ft[i] + (c31 * k1[i] + c32 * k2[i]) / h
            _lu_solve(E, piv, k3)
            # stage 4
            for i in range(n):
                u[i] = y[i] + a41 * k1[i] + a42 * k2[i] + a43 * k3[i]
            good = rhs_jit(t + cc4 * h, u, P, fu) and good
            for i in range(n):
                k4[i] = fu[i] + h * d4 * ft[i] + (c41 * k1[i] + c42 * k2[i] + c43 * k3[i]) / h
            _lu_solve(E, piv, k4)
            # stage 5
            for i in range(n):
                u[i] = y[i] + a51 * k1[i] + a52 * k2[i] + a53 * k3[i] + a54 * k4[i]
            good = rhs_jit(t + h, u, P, fu) and good
            for i in range(n):
                k5[i] = fu[i] + (c51 * k1[i] + c52 * k2[i] + c53 * k3[i] + c54 * k4[i]) / h
            _lu_solve(E, piv, k5)
            # stage 6 (embedded solution u + k5 -> solution + k6)
            for i in range(n):
                u[i] += k5[i]
            good = rhs_jit(t + h, u, P, fu) and good
            for i in range(n):
                k6[i] = fu[i] + (c61 * k1[i] + c62 * k2[i] + c63 * k3[i] + c64 * k4[i] + c65 * k5[i]) / h
            _lu_solve(E, piv, k6)
            nfev += 5
        err = 0.0
        if good:
            for i in range(n):
                ynew[i] = u[i] + k6[i]
                sk = atol + rtol * max(abs(y[i]), abs(ynew[i]))
                err += (k6[i] / sk) ** 2
            err = np.sqrt(err / n)
        if not good or not np.isfinite(err):
            # a non-finite stage: retry with a much smaller step
            h *= 0.2
            reject = True
            rejected += 1
            continue
        fac = max(1.0 / 6.0, min(5.0, err ** 0.25 / 0.9))
        hnew = h / fac
        if err > 1.0:
            reject = True
            rejected += 1
            h = hnew
            continue
        # accepted: Gustafsson's predictive controller
        steps += 1
        if steps > 1:
            facgus = (hacc / h) * (err * err / erracc) ** 0.25 / 0.9
            facgus = max(1.0 / 6.0, min(5.0, facgus))
            fac = max(fac, facgus)
            hnew = h / fac
        hacc = h
        erracc = max(1e-2, err)
        for i in range(n):
            q1[i] = h11 * k1[i] + h12 * k2[i] + h13 * k3[i] + h14 * k4[i] + h15 * k5[i]
            q2[i] = h21 * k1[i] + h22 * k2[i] + h23 * k3[i] + h24 * k4[i] + h25 * k5[i]
        t_new = t + h
        # terminal events: a sign change in the event's direction over the step, located on the
        # dense output by the Illinois method
        t_stop = t_new
        if ne > 0:
            events_jit(t_new, ynew, P, g1)
            for e in range(ne):
                if _crossed(g0[e], g1[e], directions[e]):
                    # theta in [0, 1] along the step
                    _bracket(bracket, 0.0, 1.0, g0[e], g1[e])
                    for it in range(100):
                        theta = _illinois_point(bracket)
                        _dense(y, ynew, q1, q2, theta, ym)
                        events_jit(t + theta * h, ym, P, gm)
                        if _illinois_update(bracket, theta, gm[e], h, 8.9e-16 * max(abs(t_new), 1.0)):
                            break
                    if t + bracket[1] * h < t_stop:
                        t_stop = t + bracket[1] * h
                        event = e
        # output samples in (t, t_stop]
        while k_out < m and t_out[k_out] <= t_stop:
            theta = (t_out[k_out] - t) / h
            if theta >= 1.0:
                for i in range(n):
                    Yout[i, k_out] = ynew[i]
            else:
                _dense(y, ynew, q1, q2, theta, ym)
                for i in range(n):
                    Yout[i, k_out] = ym[i]
            k_out += 1
        if event >= 0:
            _dense(y, ynew, q1, q2, (t_stop - t) / h, y_event)
            t = t_stop
            status = 1
            break
        t = t_new
        for i in range(n):
            y[i] = ynew[i]
        for e in range(ne):
            g0[e] = g1[e]
        ok = rhs_jit(t, y, P, f0)
        nfev += 1
        if not ok:
            status = -1
            break
        h = min(hnew, max_step)
        reject = False
    _finish(info, status, k_out, nfev, njev, steps, rejected, t, event)


def _rms(x, scale):
    s = 0.0
    for i in range(x.shape[0]):
        s += (x[i] / scale[i]) ** 2
    return np.sqrt(s / x.shape[0])


def _bdf_R(order, factor, R):
    """scipy's ``compute_R``: the matrix that rescales the difference array by ``factor``."""
    for i in range(order + 1):
        for j in range(order + 1):
            R[i, j] = 1.0 if i == 0 else 0.0
    for i in range(1, order + 1):
        for j in range(1, order + 1):
            R[i, j] = (i - 1 - factor * j) / i
    for i in range(1, order + 1):
        for j in range(order + 1):
            R[i, j] *= R[i - 1, j]


def _bdf_change_D(D, order, factor, R, U, RU, tmp):
    """``D[:order + 1] = (R U)^T D[:order + 1]`` (scipy's ``change_D``): a new step size."""
    _bdf_R(order, factor, R)
    _bdf_R(order, 1.0, U)
    n = D.shape[1]
    for i in range(order + 1):
        for j in range(order + 1):
            s = 0.0
            for k in range(order + 1):
                s += R[i, k] * U[k, j]
            RU[i, j] = s
    for j in range(order + 1):
        for c in range(n):
            s = 0.0
            for i in range(order + 1):
                s += RU[i, j] * D[i, c]
            tmp[j, c] = s
    for j in range(order + 1):
        for c in range(n):
            D[j, c] = tmp[j, c]


def _bdf_dense(t, t_now, h, order, D, out):
    """scipy's ``BdfDenseOutput`` at ``t``: the interpolating polynomial through the last
    ``order + 1`` points in the difference array ``D`` of step ``h`` ending at ``t_now``."""
    n = D.shape[1]
    for c in range(n):
        out[c] = D[0, c]
    p = 1.0
    for j in range(order):
        p *= (t - (t_now - h * j)) / (h * (1 + j))
        for c in range(n):
            out[c] += D[j + 1, c] * p


def bdf_solve(rhs_jit, events_jit, t0, t1, y0, P, t_out, rtol, atol, max_step, directions, Yout, y_event,
              info):
    """Integrate ``rhs_jit`` from ``t0`` to ``t1`` with the variable-order BDF/NDF method of
    :class:`scipy.integrate.BDF` (Shampine & Reichelt, SIAM J. Sci. Comput. 18, 1997: orders 1-5,
    quasi-constant step, simplified Newton with the Jacobian kept while it converges), compiled;
    arguments and ``info`` as :func:`rodas_solve` (same step choices as scipy's up to rounding)."""
    max_order = 5
    newton_maxiter = 4
    n = y0.shape[0]
    m = t_out.shape[0]
    ne = directions.shape[0]
    kappa = np.array([0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0])
    gam = np.zeros(max_order + 1)
    for k in range(1, max_order + 1):
        gam[k] = gam[k - 1] + 1.0 / k
    alpha = (1.0 - kappa) * gam
    error_const = np.empty(max_order + 1)
    for k in range(max_order + 1):
        error_const[k] = kappa[k] * gam[k] + 1.0 / (k + 1)
    newton_tol = max(10.0 * 2.220446049250313e-16 / rtol, min(0.03, np.sqrt(rtol)))
    D = np.zeros((max_order + 3, n))
    R = np.zeros((max_order + 1, max_order + 1))
    U = np.zeros((max_order + 1, max_order + 1))
    RU = np.zeros((max_order + 1, max_order + 1))
    tmp = np.zeros((max_order + 1, n))
    J = np.empty((n, n))
    E = np.empty((n, n))
    piv = np.zeros(n, np.int64)
    y = y0.copy()
    f = np.empty(n)
    y_new = np.empty(n)
    y_pred = np.empty(n)
    psi = np.empty(n)
    d = np.empty(n)
    dy = np.empty(n)
    scale = np.empty(n)
    err = np.empty(n)
    g0, g1, gm, bracket, ym = _event_arrays(ne, n)
    k_out = _start(rhs_jit, events_jit, t0, y, P, t_out, Yout, f, g0, info)
    if k_out < 0:
        return
    nfev = 1
    njev = steps = rejected = status = 0
    event = -1
    t = t0
    # initial step: scipy's select_initial_step (order 1)
    for i in range(n):
        scale[i] = atol + rtol * abs(y[i])
    d0 = _rms(y, scale)
    d1 = _rms(f, scale)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t1 - t0)
    for i in range(n):
        ym[i] = y[i] + h0 * f[i]
    rhs_jit(t + h0, ym, P, dy)
    nfev += 1
    for i in range(n):
        err[i] = dy[i] - f[i]
    d2 = _rms(err, scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = np.sqrt(0.01 / max(d1, d2))
    h_abs = min(100.0 * h0, h1, t1 - t0, max_step)
    okj = _fd_jacobian(rhs_jit, t, y, f, P, J)
    nfev += n
    njev += 1
    if not okj:                  # a non-finite first Jacobian: no step can start (status -2, t0)
        _finish(info, -2, k_out, nfev, njev, 0, 0, t, -1)
        return
    for i in range(n):
        D[0, i] = y[i]
        D[1, i] = f[i] * h_abs
    order = 1
    n_equal = 0
    lu_ok = False
    while t < t1:
        min_step = 10.0 * 2.220446049250313e-16 * max(abs(t), 1e-300)   # scipy: 10 ulp(t)
        if h_abs > max_step:
            _bdf_change_D(D, order, max_step / h_abs, R, U, RU, tmp)
            h_abs = max_step
            n_equal = 0
            lu_ok = False
        elif h_abs < min_step:
            _bdf_change_D(D, order, min_step / h_abs, R, U, RU, tmp)
            h_abs = min_step
            n_equal = 0
            lu_ok = False
        current_jac = False
        accepted = False
        failed = False
        n_iter = 0
        error_norm = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                failed = True
                break
            t_new = t + h_abs
            if t_new > t1:
                t_new = t1
                _bdf_change_D(D, order, (t_new - t) / h_abs, R, U, RU, tmp)
                n_equal = 0
                lu_ok = False
            h = t_new - t
            h_abs = h
            for i in range(n):
                s = 0.0
                for j in range(order + 1):
                    s += D[j, i]
                y_pred[i] = s
                scale[i] = atol + rtol * abs(s)
                s = 0.0
                for j in range(1, order + 1):
                    s += D[j, i] * gam[j]
                psi[i] = s / alpha[order]
            c = h / alpha[order]
            converged = False
            while not converged:
                if not lu_ok:
                    for i in range(n):
                        for j in range(n):
                            E[i, j] = -c * J[i, j]
                        E[i, i] += 1.0
                    lu_ok = _lu_factor(E, piv)
                # the simplified Newton iteration (scipy's solve_bdf_system)
                for i in range(n):
                    y_new[i] = y_pred[i]
                    d[i] = 0.0
                dy_norm_old = -1.0
                n_iter = 0
                if lu_ok:
                    for k in range(newton_maxiter):
                        n_iter = k + 1
                        good = rhs_jit(t_new, y_new, P, f)
                        nfev += 1
                        if not good:
                            break
                        for i in range(n):
                            dy[i] = c * f[i] - psi[i] - d[i]
                        _lu_solve(E, piv, dy)
                        dy_norm = _rms(dy, scale)
                        rate = -1.0
                        if dy_norm_old >= 0.0:
                            rate = dy_norm / dy_norm_old
                        if rate >= 0.0 and (rate >= 1.0 or rate ** (newton_maxiter - k) / (1.0 - rate) * dy_norm > newton_tol):
                            break
                        for i in range(n):
                            y_new[i] += dy[i]
                            d[i] += dy[i]
                        if dy_norm == 0.0 or (rate >= 0.0 and rate / (1.0 - rate) * dy_norm < newton_tol):
                            converged = True
                            break
                        dy_norm_old = dy_norm
                if not converged:
                    if current_jac:
                        break
                    rhs_jit(t_new, y_pred, P, f)
                    _fd_jacobian(rhs_jit, t_new, y_pred, f, P, J)
                    nfev += n + 1
                    njev += 1
                    lu_ok = False
                    current_jac = True
            if not converged:
                _bdf_change_D(D, order, 0.5, R, U, RU, tmp)
                h_abs *= 0.5
                n_equal = 0
                lu_ok = False
                rejected += 1
                continue
            safety = 0.9 * (2 * newton_maxiter + 1) / (2 * newton_maxiter + n_iter)
            for i in range(n):
                scale[i] = atol + rtol * abs(y_new[i])
                err[i] = error_const[order] * d[i]
            error_norm = _rms(err, scale)
            if not np.isfinite(error_norm) or error_norm > 1.0:
                factor = 0.2
                if np.isfinite(error_norm):
                    factor = max(0.2, safety * error_norm ** (-1.0 / (order + 1)))
                _bdf_change_D(D, order, factor, R, U, RU, tmp)
                h_abs *= factor
                n_equal = 0
                rejected += 1
            else:
                accepted = True
        if failed:
            status = -1
            break
        steps += 1
        n_equal += 1
        t_old = t
        t = t_new
        for i in range(n):
            y[i] = y_new[i]
            D[order + 2, i] = d[i] - D[order + 1, i]
            D[order + 1, i] = d[i]
        for j in range(order, -1, -1):
            for i in range(n):
                D[j, i] += D[j + 1, i]
        # events and output on the interpolant through this step (before any step/order change)
        t_stop = t
        if ne > 0:
            events_jit(t, y, P, g1)
            for e in range(ne):
                if _crossed(g0[e], g1[e], directions[e]):
                    # the time itself in [t_old, t]
                    _bracket(bracket, t_old, t, g0[e], g1[e])
                    for it in range(100):
                        tm = _illinois_point(bracket)
                        _bdf_dense(tm, t, h_abs, order, D, ym)
                        events_jit(tm, ym, P, gm)
                        if _illinois_update(bracket, tm, gm[e], 1.0, 8.9e-16 * max(abs(t), 1.0)):
                            break
                    if bracket[1] < t_stop:
                        t_stop = bracket[1]
                        event = e
        while k_out < m and t_out[k_out] <= t_stop:
            if t_out[k_out] >= t:
                for i in range(n):
                    Yout[i, k_out] = y[i]
            else:
                _bdf_dense(t_out[k_out], t, h_abs, order, D, ym)
                for i in range(n):
                    Yout[i, k_out] = ym[i]
            k_out += 1
        if event >= 0:
            _bdf_dense(t_stop, t, h_abs, order, D, y_event)
            t = t_stop
            status = 1
            break
        for e in range(ne):
            g0[e] = g1[e]
        if n_equal < order + 1:
            continue
        # order and step selection (scipy's)
        error_m_norm = np.inf
        error_p_norm = np.inf
        if order > 1:
            for i in range(n):
                err[i] = error_const[order - 1] * D[order, i]
            error_m_norm = _rms(err, scale)
        if order < max_order:
            for i in range(n):
                err[i] = error_const[order + 1] * D[order + 2, i]
            error_p_norm = _rms(err, scale)
        fm = error_m_norm ** (-1.0 / order) if error_m_norm > 0.0 else np.inf
        f0_ = error_norm ** (-1.0 / (order + 1)) if error_norm > 0.0 else np.inf
        fp = error_p_norm ** (-1.0 / (order + 2)) if error_p_norm > 0.0 else np.inf
        delta = 0
        best = fm
        if f0_ > best:
            best = f0_
            delta = 1
        if fp > best:
            best = fp
            delta = 2
        order += delta - 1
        factor = min(10.0, safety * best)
        h_abs *= factor
        _bdf_change_D(D, order, factor, R, U, RU, tmp)
        n_equal = 0
        lu_ok = False
    _finish(info, status, k_out, nfev, njev, steps, rejected, t, event)


def bdf_batch(rhs_jit, events_jit, t0, t1, Y0, P, t_out, rtol, atol, max_step, directions, Yout, Y_event,
              info):
    """:func:`bdf_solve` for many cases across the cores, as :func:`rodas_batch`."""
    for c in prange(Y0.shape[0]):
        bdf_solve(rhs_jit, events_jit, t0, t1[c], Y0[c], P[c], t_out, rtol, atol, max_step[c], directions,
                  Yout[c], Y_event[c], info[c])


def rodas_batch(rhs_jit, events_jit, t0, t1, Y0, P, t_out, rtol, atol, max_step, directions, Yout, Y_event,
                info):
    """:func:`rodas_solve` for many cases, each with its own step control, across the cores
    (``prange`` when compiled with ``parallel=True``): case ``c`` is ``t1[c]``, ``Y0[c]``, ``P[c]``, ``max_step[c]``,
    ``Yout[c]``, ``Y_event[c]``, ``info[c]`` (its samples are those of ``t_out`` up to ``t1[c]``)."""
    for c in prange(Y0.shape[0]):
        rodas_solve(rhs_jit, events_jit, t0, t1[c], Y0[c], P[c], t_out, rtol, atol, max_step[c], directions,
                    Yout[c], Y_event[c], info[c])


def ros2_grid(rhs_jit, y0, P, step, n_out, substeps, jac_every, gamma, jac_step, Y, store, LU, PIV, FT):
    """The fixed-grid ROS2 replay of :mod:`vehsim.analysis.replay_grid` (its docstring gives the
    method), compiled next to the right-hand side: ``Y[:, k]`` the state at ``k * step``,
    ``substeps`` steps per sample, the Jacobian by forward differences of ``jac_step *
    max(|y_j|, 1)`` every ``jac_every`` steps (at the first step of a sample when it divides
    ``substeps``). Returns the number of good samples (``n_out`` unless a state
    became non-finite).

    With ``store`` true the step's matrix is kept for :func:`ros2_grid_frozen`: ``LU[m]``, ``PIV[m]``
    the LU factors of the ``m``-th ``W = I - gamma h J`` and ``FT[s]`` the time derivative ``f_t`` of
    step ``s`` (together the frozen matrix of the time-augmented system); else those arrays are not
    touched (any shape). Storing changes no operation of the replay."""
    n = y0.shape[0]
    h = step / substeps
    y = y0.copy()
    for i in range(n):
        Y[i, 0] = y[i]
    f0 = np.empty(n)
    fh = np.empty(n)
    f1 = np.empty(n)
    ft = np.empty(n)
    yp = np.empty(n)
    fp = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    W = np.empty((n, n))
    piv = np.zeros(n, np.int64)
    m = -1
    for k in range(1, n_out):
        for j in range(substeps):
            t = (k - 1) * step + j * h
            rhs_jit(t, y, P, f0)
            rhs_jit(t + 0.5 * h, y, P, fh)
            if j % jac_every == 0:              # W = I - gamma h J on a fixed schedule (a W-method)
                for i in range(n):
                    yp[i] = y[i]
                for c in range(n):              # forward differences, as replay_grid.forward_jacobian
                    hc = (y[c] + jac_step * max(abs(y[c]), 1.0)) - y[c]
                    yp[c] = y[c] + hc
                    rhs_jit(t, yp, P, fp)
                    yp[c] = y[c]
                    for r in range(n):
                        W[r, c] = -gamma * h * ((fp[r] - f0[r]) / hc)
                    W[c, c] += 1.0
                _lu_factor(W, piv)
                m += 1
                if store:
                    for r in range(n):
                        PIV[m, r] = piv[r]
                        for c in range(n):
                            LU[m, r, c] = W[r, c]
            for i in range(n):
                ft[i] = (fh[i] - f0[i]) / (0.5 * h)
                k1[i] = f0[i] + gamma * h * ft[i]
            if store:
                for i in range(n):
                    FT[(k - 1) * substeps + j, i] = ft[i]
            _lu_solve(W, piv, k1)
            for i in range(n):
                yp[i] = y[i] + h * k1[i]
            rhs_jit(t + h, yp, P, f1)
            for i in range(n):
                k2[i] = f1[i] - 2.0 * k1[i] - gamma * h * ft[i]
            _lu_solve(W, piv, k2)
            for i in range(n):
                y[i] = y[i] + h * (1.5 * k1[i] + 0.5 * k2[i])
        for i in range(n):
            if not np.isfinite(y[i]):
                return k
        for i in range(n):
            Y[i, k] = y[i]
    return n_out


def ros2_grid_batch(rhs_jit, Y0, P, step, n_out, substeps, jac_every, gamma, jac_step, Y, good):
    """:func:`ros2_grid` for parameter copies ``P[c]`` (and starts ``Y0[c]``) on the same grid,
    across the cores: ``Y[c]``, ``good[c]`` as one replay each (each copy bit-identical to its
    own :func:`ros2_grid` call)."""
    n = Y0.shape[1]
    LU = np.zeros((1, n, n))                    # not stored (store = 0): never written
    PIV = np.zeros((1, n), np.int64)
    FT = np.zeros((1, n))
    for c in prange(Y0.shape[0]):
        good[c] = ros2_grid(rhs_jit, Y0[c], P[c], step, n_out, substeps, jac_every, gamma, jac_step, Y[c], 0, LU,
                            PIV, FT)


def ros2_grid_frozen(rhs_jit, y0, P, step, n_out, substeps, jac_every, gamma, LU, PIV, FT, Y):
    """A sensitivity copy: :func:`ros2_grid` of the parameters ``P`` with the matrices of another
    replay (the base's ``LU``, ``PIV``, ``FT`` stored by ``ros2_grid(..., store=1)``) instead of its
    own: per step 2 right-hand-side evaluations and 2 solves, no Jacobian, no factorisation (the
    full replay: 3 evaluations, the Jacobian's ``n`` every ``jac_every`` steps, one factorisation).

    ROS2 is a W-method, of order 2 whatever matrix stands in for the Jacobian (Verwer et al. 1999),
    here for the time-augmented system ``(y, t)``, whose matrix has ``f_t`` as its last column: so
    this is an order-2 integration of the copy's own system, and ``(copy - base) / dp`` is the
    derivative of the base's discrete scheme with its matrices held, a smooth function of the
    parameters (no Jacobian differences in it). The copy is a sensitivity, not a replay of ``P``:
    ``ros2_grid`` of ``P`` differs from it by the change of the error constant with ``W``.
    ``Y``, the return value: as :func:`ros2_grid`."""
    n = y0.shape[0]
    h = step / substeps
    y = y0.copy()
    for i in range(n):
        Y[i, 0] = y[i]
    f0 = np.empty(n)
    f1 = np.empty(n)
    yp = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    m = -1
    for k in range(1, n_out):
        for j in range(substeps):
            t = (k - 1) * step + j * h
            s = (k - 1) * substeps + j
            if j % jac_every == 0:
                m += 1
            rhs_jit(t, y, P, f0)
            for i in range(n):
                k1[i] = f0[i] + gamma * h * FT[s, i]
            _lu_solve(LU[m], PIV[m], k1)
            for i in range(n):
                yp[i] = y[i] + h * k1[i]
            rhs_jit(t + h, yp, P, f1)
            for i in range(n):
                k2[i] = f1[i] - 2.0 * k1[i] - gamma * h * FT[s, i]
            _lu_solve(LU[m], PIV[m], k2)
            for i in range(n):
                y[i] = y[i] + h * (1.5 * k1[i] + 0.5 * k2[i])
        for i in range(n):
            if not np.isfinite(y[i]):
                return k
        for i in range(n):
            Y[i, k] = y[i]
    return n_out


def ros2_grid_frozen_batch(rhs_jit, Y0, P, step, n_out, substeps, jac_every, gamma, LU, PIV, FT, Y, good):
    """:func:`ros2_grid_frozen` for the copies ``P[c]`` (starts ``Y0[c]``) of one base across the
    cores: ``Y[c]``, ``good[c]``."""
    for c in prange(Y0.shape[0]):
        good[c] = ros2_grid_frozen(rhs_jit, Y0[c], P[c], step, n_out, substeps, jac_every, gamma, LU, PIV, FT, Y[c])


def jacobian_at(rhs_jit, t, y, f0, P, J):
    """:func:`_fd_jacobian` as an entry point: the compiled Jacobian that
    :meth:`vehsim.vehicle.compiled.CompiledRhs.jacobian` hands a scipy solver or the linear analysis."""
    return _fd_jacobian(rhs_jit, t, y, f0, P, J)


def samples_at(rhs_jit, ts, ys, P, out):
    """``out[k]``, the derivative at ``(ts[k], ys[k])`` for every sample ``k`` (a result's body
    signals); whether all are finite. Compiled without the GIL: the fits' replay threads evaluate
    their runs' signals side by side."""
    ok = True
    for k in range(ts.shape[0]):
        ok = rhs_jit(ts[k], ys[k], P, out[k]) and ok
    return ok


#: The loops, in the order of their source (:func:`loop_source`), and the helpers they call.
_LOOP_FUNCTIONS = (_fd_jacobian, _lu_factor, _lu_solve, _dense, _event_arrays, _start, _finish, _crossed, _bracket,
                   _illinois_point, _illinois_update, rodas_solve, _rms, _bdf_R, _bdf_change_D, _bdf_dense, bdf_solve,
                   bdf_batch, rodas_batch, ros2_grid, ros2_grid_batch, ros2_grid_frozen, ros2_grid_frozen_batch,
                   jacobian_at, samples_at)
#: The entry points (:func:`bind`); those of :data:`RHS_ONLY` take the right-hand side only.
LOOPS = ("rodas_solve", "bdf_solve", "rodas_batch", "bdf_batch", "ros2_grid", "ros2_grid_batch", "ros2_grid_frozen",
         "ros2_grid_frozen_batch", "jacobian_at", "samples_at")
#: The entry points that take the right-hand side only (no events).
RHS_ONLY = ("ros2_grid", "ros2_grid_batch", "ros2_grid_frozen", "ros2_grid_frozen_batch", "jacobian_at", "samples_at")
#: The entry points compiled without the GIL (called from the fits' replay threads).
NOGIL = ("ros2_grid", "ros2_grid_frozen", "samples_at")
#: Called from other loop functions (every loop function but the entry points): registered with
#: ``numba.extending.register_jitable``.
_CALLEES = tuple(f for f in _LOOP_FUNCTIONS if f.__name__ not in LOOPS)


def loop_source() -> str:
    """Source text of the loop functions (read once); :func:`python_loop` runs it as Python."""
    if not _SOURCE:
        _SOURCE.append("\n\n".join(inspect.getsource(f) for f in _LOOP_FUNCTIONS))
    return _SOURCE[0]


_SOURCE = []


def python_loop(rhs, jac, events):
    """The loops as plain Python on the given callables (the numpy engine): ``name -> function`` of the
    remaining arguments, as :func:`bind`. The small linear-algebra helpers are replaced by their
    numpy/LAPACK equivalents (:func:`_numpy_helpers`: the same operations, vectorised; element
    loops in Python cost ~1 ms per step), and the Jacobian by ``jac(t, y, f0, P, J) -> finite``
    (the numpy engine's one vectorised call of the same rule)."""
    scope = {"np": np, "prange": range}
    exec(compile(loop_source(), __file__, "exec"), scope)   # noqa: S102 - this module's own source
    scope.update(_numpy_helpers())
    scope["_fd_jacobian"] = lambda rhs_jit, t, y, f0, P, J: jac(t, y, f0, P, J)
    return _bound({name: scope[name] for name in LOOPS}, rhs, events)


def _bound(functions, rhs, events):
    return {name: functools.partial(function, rhs) if name in RHS_ONLY else
            functools.partial(function, rhs, events) for name, function in functions.items()}


def function_types():
    """The numba types of the two functions a loop takes: ``rhs(t, y, P, dy) -> finite`` and
    ``events(t, y, P, g) -> True`` (``y``, ``P``, ``dy``, ``g`` C-contiguous float64 vectors)."""
    from numba import types  # lazy: numba only when compiling

    vector = types.float64[::1]
    rhs = types.FunctionType(types.boolean(types.float64, vector, vector, vector))
    return rhs, rhs


def _signature(name):
    from numba import types  # lazy: numba only when compiling

    f64, i64, b1 = types.float64, types.int64, types.boolean
    vector, matrix, cube = f64[::1], f64[:, ::1], f64[:, :, ::1]
    rhs, events = function_types()
    if name.endswith("_solve"):
        return types.none(rhs, events, f64, f64, vector, vector, vector, f64, f64, f64, vector, matrix, vector, vector)
    if name.endswith("_batch") and not name.startswith("ros2"):
        return types.none(rhs, events, f64, vector, matrix, matrix, vector, f64, f64, vector, vector, cube, matrix,
                          matrix)
    imatrix = i64[:, ::1]
    if name == "jacobian_at":
        return b1(rhs, f64, vector, vector, vector, matrix)
    if name == "samples_at":
        return b1(rhs, vector, matrix, vector, matrix)
    if name == "ros2_grid":
        return i64(rhs, vector, vector, f64, i64, i64, i64, f64, f64, matrix, i64, cube, imatrix, matrix)
    if name == "ros2_grid_batch":
        return types.none(rhs, matrix, matrix, f64, i64, i64, i64, f64, f64, cube, i64[::1])
    if name == "ros2_grid_frozen":
        return i64(rhs, vector, vector, f64, i64, i64, i64, f64, cube, imatrix, matrix, matrix)
    return types.none(rhs, matrix, matrix, f64, i64, i64, i64, f64, cube, imatrix, matrix, cube, i64[::1])


def compiled_loop(name):
    """The numba dispatcher of loop ``name`` (one of :data:`LOOPS`), compiled once for every model:
    the right-hand side and events are arguments of :func:`function_types` (first-class functions),
    so numba's on-disk cache holds one copy of each loop for all generated modules, and a loop is
    compiled (or loaded) only when a call needs it. The ``*_batch`` loops run their cases
    across numba's threads (``parallel=True``)."""
    if name not in _JITTED:
        import numba  # lazy: numba only when compiling
        from numba.extending import register_jitable  # lazy: numba only when compiling

        if not _JITTED:
            from ..kernels import register_with_numba  # lazy: numba only when compiling

            register_with_numba()            # the laws _fd_jacobian calls
            for function in _CALLEES:
                register_jitable(function)
            globals()["prange"] = numba.prange
        function = globals()[name]
        if name.endswith("_batch"):
            from .threads import wait_policy  # lazy: vehsim.vehicle.threads is numba's edge
            wait_policy()                    # before numba starts its threads (at the first parallel loop)
            # the batch calls its single loop compiled (not inlined again: measured, that doubled its compile)
            single = _BATCH_OF[name]
            scope = dict(function.__globals__, **{single: compiled_loop(single)})
            clone = _PythonFunction(function.__code__, scope, function.__name__, function.__defaults__)
            clone.__qualname__, clone.__module__ = function.__qualname__, function.__module__
            function = clone
        # NOGIL: a fit replays its runs at one point, takes their sensitivity copies and evaluates their
        # signals in Python threads (vehicle_fit.predict_runs, copy_predictions)
        options = {"cache": True, "error_model": "numpy", "parallel": name.endswith("_batch"),
                   "nogil": name in NOGIL}
        _JITTED[name] = numba.njit(_signature(name), **options)(function)
    return _JITTED[name]


#: The single loop each batch runs per case.
_BATCH_OF = {"bdf_batch": "bdf_solve", "rodas_batch": "rodas_solve", "ros2_grid_batch": "ros2_grid",
             "ros2_grid_frozen_batch": "ros2_grid_frozen"}


_JITTED = {}


class CompiledLoops:
    """``loops[name]``: the compiled loop ``name`` (:data:`LOOPS`) with the right-hand side and events
    of one generated module bound as its first arguments (:func:`compiled_loop`; each loop compiled
    or loaded from the cache on first use)."""

    def __init__(self, rhs, events):
        self.dispatchers = (rhs, events)
        self.functions = tuple(_FunctionAddress(f, t) for f, t in zip(self.dispatchers, function_types()))
        self._bound = {}

    def __getitem__(self, name):
        if name not in self._bound:
            if name not in LOOPS:
                raise KeyError(f"no loop {name!r}; the loops are {', '.join(LOOPS)}")
            function = compiled_loop(name)
            if name.endswith("_batch"):
                function = _capped(function)
            self._bound.update(_bound({name: function}, *self.functions))
        return self._bound[name]


class _FunctionAddress:
    """A compiled function handed to a loop by its address (numba's ``__wrapper_address__``
    protocol), its numba type fixed (``_numba_type_``). Measured per loop call from Python: 108 us
    with the three dispatchers themselves (numba looks up each one's compiled version), 19 us this
    way, 11 us for a loop compiled with the model as before (benchmarks/compile_cost.py's notes)."""

    def __init__(self, dispatcher, function_type):
        from numba.experimental.function_type import _get_wrapper_address  # lazy: numba only when compiling

        self.dispatcher = dispatcher              # keeps the compiled code alive
        self._numba_type_ = function_type
        self._address = _get_wrapper_address(dispatcher, function_type.signature)

    def __wrapper_address__(self):
        return self._address

    def signature(self):
        return self._numba_type_.signature


def _capped(loop):
    """``loop`` run with numba's threads capped as :mod:`vehsim.vehicle.threads` says (per call: the
    cap is per thread, and a sweep worker's tasks may run on several)."""
    from .threads import apply_loop_threads  # lazy: vehsim.vehicle.threads is numba's edge

    def run(*args):
        apply_loop_threads()
        return loop(*args)

    run.loop = loop
    return run


def _numpy_helpers():
    """numpy versions of :func:`_lu_factor`, :func:`_lu_solve`, :func:`_rms`, :func:`_bdf_change_D`,
    :func:`_bdf_dense` and :func:`_dense` for :func:`python_loop`."""
    from scipy.linalg import lu_factor, lu_solve  # lazy: the numpy engine's loop only

    def lu_factor_(A, piv):
        if not np.all(np.isfinite(A)):
            return False
        lu, p = lu_factor(A, check_finite=False)
        A[:] = lu
        piv[:] = p
        return bool(np.all(np.diag(lu) != 0.0))

    def lu_solve_(A, piv, b):
        b[:] = lu_solve((A, piv), b, check_finite=False)

    def rms(x, scale):
        return float(np.sqrt(np.mean((x / scale) ** 2)))

    def R_of(order, factor):
        i = np.arange(1, order + 1)[:, None]
        j = np.arange(1, order + 1)
        M = np.zeros((order + 1, order + 1))
        M[1:, 1:] = (i - 1 - factor * j) / i
        M[0] = 1.0
        return np.cumprod(M, axis=0)

    def change_D(D, order, factor, R, U, RU, tmp):
        RU_ = R_of(order, factor) @ R_of(order, 1.0)
        D[:order + 1] = RU_.T @ D[:order + 1]

    def bdf_dense(t, t_now, h, order, D, out):
        x = (t - (t_now - h * np.arange(order))) / (h * (1 + np.arange(order)))
        out[:] = D[0] + np.cumprod(x) @ D[1:order + 1]

    def dense(y0, y1, q1, q2, theta, out):
        s1 = 1.0 - theta
        out[:] = y0 * s1 + theta * (y1 + s1 * (q1 + theta * q2))

    return {"_lu_factor": lu_factor_, "_lu_solve": lu_solve_, "_rms": rms, "_bdf_change_D": change_D,
            "_bdf_dense": bdf_dense, "_dense": dense}
