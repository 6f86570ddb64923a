r"""Replays on a fixed time grid: the replay error as a smooth function of the tire parameters.

An adaptive solver (LSODA) chooses its steps, orders and corrector iterations from error tests,
so its solution jumps by about ``rtol`` whenever a parameter or a last bit of the input tips one
of those decisions; a forward difference divides that jump by its step and a fold refit walks on
it. On the shipped vehicle set that made the numpy and numba replays of a diagnosis drift apart
(issue 14). :func:`replay_on_grid` integrates the same right-hand side (either engine) with a
linearly implicit Rosenbrock method on a fixed grid aligned with the input samples: no step
control, no iteration, so the replay is a smooth, deterministic function of the parameters and
the inputs, and differences at any step above the rounding level are clean.

The method is ROS2 (Verwer, Spee, Blom & Hundsdorfer, SIAM J. Sci. Comput. 20, 1999),
second order, L-stable (the stiff wheel-spin modes, up to ~10^4 1/s for a locked wheel, are
damped at any step), written for the non-autonomous system by carrying time as a state::

    W = I - gamma h J,   gamma = 1 + 1/sqrt(2)
    W k1 = f(t, y) + gamma h f_t
    W k2 = f(t + h, y + h k1) - 2 k1 - gamma h f_t
    y(t + h) = y + h (3 k1 + k2) / 2

with ``J`` the right-hand side's Jacobian (forward differences, :data:`JAC_STEP`) and ``f_t`` the
time derivative of the inputs over the step (a difference over half a step: the inputs are linear
between their samples). The step is the input sample step divided by :data:`SUBSTEPS`; the
integration error at the default (5 ms on 10 ms samples) is measured against LSODA at rtol
1e-9 in ``benchmarks/vehicle_verdicts.py`` and documented in docs/vehicle-diagnosis.md.

Sensitivity copies (issue 19)
-----------------------------
A fit's Jacobian column is ``(replay(p + dp) - replay(p)) / dp``. An independent replay of
``p + dp`` builds its own ``J`` (``n`` evaluations) and factorises its own ``W`` at every update.
A *copy* (:func:`replay_copies_on_grid`) integrates the system of ``p + dp`` with the base
replay's matrices instead, kept by :func:`replay_on_grid_kept` (:class:`FrozenSteps`: the LU of
each ``W`` and each step's ``f_t``, which is the last column of the time-augmented system's
matrix): 2 evaluations and 2 solves per step, no Jacobian, no factorisation. ROS2 is a W-method,
of order 2 for any matrix, so a copy is an order-2 integration of its own system, and ``(copy -
base) / dp`` is the derivative of the base's discrete scheme with its matrices held: smooth in
the parameters and the inputs (no difference of Jacobians in it), the same on both engines (the
numpy engine runs the copies in lockstep, one solve per stage for all copies). It is not the
derivative of the replay: that also moves ``W`` with ``p``, which for the stiff tire and wheel
modes (``h |lambda| >> 1``) changes the step's result at first order in ``h``; the two columns
differ by O(h), about 1 % at the default 5 ms (measured in ``benchmarks/sensitivities.py`` and
docs/vehicle-diagnosis.md section 3). So a copy is a sensitivity, never a prediction: it differs
from the replay at its own parameters, and :class:`~vehsim.analysis.vehicle_fit.VehicleFitProblem`
never caches it as one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["replay_on_grid", "replay_many_on_grid", "SUBSTEPS", "GAMMA", "grid_substeps", "brake_law_substeps",
           "grid_outcome", "FrozenSteps", "replay_copies_on_grid"]

#: Integration steps per input sample (5 ms on 10 ms samples).
SUBSTEPS = 2
#: Least steps per input sample of a run whose wheels lock or spin (:func:`grid_substeps`): the
#: held wheel's stick law is stiff (~5000 1/s) and switches; at 5 ms ROS2 chatters (the shipped-style
#: locked-wheel stop replayed at 18x the noise). A braked run that locks takes at least
#: :func:`brake_law_substeps`' steps (1.25 ms let a rear wheel of the independent car's stop with
#: base single stick at 0.597 rad/s, issue 14).
LOCKED_SUBSTEPS = 8
#: ROS2's gamma, 1 + 1/sqrt(2) (L-stable).
GAMMA = 1.0 + 1.0 / np.sqrt(2.0)


#: Relative step of the Jacobian's forward differences, ``JAC_STEP * max(|y_j|, 1)``: its rounding
#: error (~eps / JAC_STEP = 2e-11 relative) is far below the engines' forward-difference rule's
#: (~sqrt(eps) = 1.5e-8), which reached the replay and its sensitivities; the truncation error
#: (~JAC_STEP) is smooth in the parameters and only changes ROS2's error constant: ROS2 is a
#: W-method (order 2 for any matrix in place of ``J``). Until issue 19 these were central differences
#: (2n evaluations per step instead of n; the replays and sensitivities agree to the rounding level,
#: docs/performance.md).
JAC_STEP = 1e-5


def forward_jacobian(fun, t, y, f0):
    """``d fun / d y`` by forward differences in one vectorised call (the numpy engine's), as the
    compiled loop (:func:`vehsim.vehicle.ode_compiled.ros2_grid`)."""
    Y, h = _jacobian_states(y)
    return (fun(t, Y) - f0[:, None]) / h


def _jacobian_states(y):
    """The forward differences' states ``y + h_j e_j`` (columns) and steps ``h`` (the representable ones)."""
    h = (y + JAC_STEP * np.maximum(np.abs(y), 1.0)) - y
    return y[:, None] + np.diag(h), h


def central_jacobian(fun, t, y):
    """``d fun / d y`` by central differences in one vectorised call (kept for comparison)."""
    h = JAC_STEP * np.maximum(np.abs(y), 1.0)
    Y = np.concatenate([y[:, None] + np.diag(h), y[:, None] - np.diag(h)], axis=1)
    F = fun(t, Y)
    n = y.size
    return (F[:, :n] - F[:, n:]) / (2.0 * h)


def _system(test, tire, engine):
    from ..vehicle.compiled import select_engine  # lazy: the vehicle engines load only when a replay runs
    from ..vehicle.road import resolve_road  # lazy: the vehicle engines load only when a replay runs
    from ..vehicle.two_track import TwoTrackSystem  # lazy: the vehicle engines load only when a replay runs
    resolved = resolve_road(None, tire)
    prepared = test.maneuver.prepare(test.vehicle, resolved)
    system = TwoTrackSystem(test.vehicle, resolved, prepared)
    compiled, _ = select_engine(engine, system)
    if compiled is None:
        (f, jac), name = _numpy_rhs(system), "numpy"
    else:
        f, jac, name = compiled, compiled, "numba"
    return system, prepared, f, jac, name


def _numpy_rhs(system):
    """``(f, jac)`` of a numpy system: its right-hand side and forward-difference Jacobian."""
    def f(t, y):
        return system.evaluate(t, y)

    def jac(t, y, f0):
        return forward_jacobian(system.evaluate, t, y, f0)
    return f, jac


def jacobian_every(substeps) -> int:
    """Steps between Jacobian updates: once per input sample (at its first step), except on the
    :data:`LOCKED_SUBSTEPS` grid of a wheel spinning or locking without a brake-law step
    (:func:`grid_substeps`), whose stick law switches within a sample: every step there. On a
    brake-law grid (:func:`brake_law_substeps`) the stick mode is stable whatever the Jacobian
    (``h |lambda| <= 2``, Heun's interval), so one per sample serves. A fixed schedule, independent
    of the parameters."""
    return 1 if substeps == LOCKED_SUBSTEPS else substeps


def brake_law_substeps(test) -> int:
    r"""Steps per input sample that keep the brake's Coulomb hold stable on a run of ``test``: the
    step ``h = step / n`` with ``h <= omega_reg I_w / T_b,max`` (``T_b,max`` the run's largest
    measured brake torque on any wheel; 1 without brake torque).

    Derivation: the hold (:func:`vehsim.vehicle.laws.wheel_spin_law`, ``I_w domega/dt = |s|
    T_free - s T_b``, ``s = tanh(omega / omega_reg)``) has at ``omega = 0`` the one-sided rates
    ``lambda = -(T_b -+ T_free) / (omega_reg I_w)``, at most ``2 T_b / (omega_reg I_w)`` in size
    while the wheel is held (``|T_free| < T_b``). ROS2 with a stale or zero Jacobian is Heun's
    method (``W = I``), stable for ``h lambda`` in ``[-2, 0]``: the bound keeps the stick mode
    stable whatever Jacobian the step uses, and a wheel arriving at 0 under the full brake moves by
    at most ``h T_b / I_w <= omega_reg`` per step, so it cannot jump across the band where the
    hold acts (at 1.25 ms and 1500 N m it moved 1.9 rad/s against ``omega_reg`` = 0.2 and stuck
    at 0.6 rad/s instead of 0). 1500 N m, 1 kg m^2, 0.2 rad/s, 10 ms samples: 75 steps.
    """
    if test.torque is None:
        return 1
    brake = float(max(-np.min(np.asarray(test.torque, float)), 0.0))
    v = test.vehicle
    step = float(test.maneuver.step_s)
    return max(1, int(np.ceil(step * brake / (v.brake_smoothing_radps * v.wheel_inertia_kgm2))))


def _step_evaluations(batched, t, y, h, jacobian):
    """A ROS2 step's evaluations at ``y`` in one ``batched(times, Y)`` call (:func:`_ros2_numpy`):
    ``(F, hj)`` with the columns of ``F`` ``f(t, y)`` and ``f(t + h/2, y)``, preceded with
    ``jacobian`` by ``f(t, y + hj_j e_j)`` for the forward differences' states and steps ``hj``
    (:func:`_jacobian_states`; ``hj`` None without)."""
    if not jacobian:
        return batched([t, t + 0.5 * h], np.stack([y, y], axis=1)), None
    states, hj = _jacobian_states(y)
    return batched([t] * (y.size + 1) + [t + 0.5 * h], np.concatenate([states, y[:, None], y[:, None]], axis=1)), hj


def _ros2_numpy(f, jac, y, step, n_out, substeps, gamma, store=False, batched=None):
    """The ROS2 loop in Python (numpy engine): states (n, n_out), the number of good samples and, with
    ``store``, the :class:`FrozenSteps` of the replay (its matrices ``W`` and time derivatives, as
    the compiled loop's ``store``), else None. ``batched(times, Y)``, if given, is ``f`` at each
    column of ``Y`` and its time in one call (:func:`_numpy_fast_path`): a step's ``f(t, y)`` and
    ``f(t + h/2, y)``, with the Jacobian's ``n`` states where it is updated, are one call; else ``f``
    and ``jac`` are called one by one."""
    n = y.size
    h = step / substeps
    eye = np.eye(n)
    every = jacobian_every(substeps)
    Y = np.empty((n, n_out))
    Y[:, 0] = y
    y0 = y
    Ws, FT = [], []
    for k in range(1, n_out):
        for j in range(substeps):
            t = (k - 1) * step + j * h
            update = j % every == 0
            if batched is None:
                f0 = f(t, y)
                ft = (f(t + 0.5 * h, y) - f0) / (0.5 * h)
                if update:
                    W = eye - gamma * h * jac(t, y, f0)
            elif update:
                F, hj = _step_evaluations(batched, t, y, h, jacobian=True)
                f0 = F[:, n]
                ft = (F[:, n + 1] - f0) / (0.5 * h)
                W = eye - gamma * h * ((F[:, :n] - f0[:, None]) / hj)
            else:
                F, _ = _step_evaluations(batched, t, y, h, jacobian=False)
                f0 = F[:, 0]
                ft = (F[:, 1] - f0) / (0.5 * h)
            if update:
                Ws.append(W)
            FT.append(ft)
            k1 = np.linalg.solve(W, f0 + gamma * h * ft)
            k2 = np.linalg.solve(W, f(t + h, y + h * k1) - 2.0 * k1 - gamma * h * ft)
            y = y + h * (1.5 * k1 + 0.5 * k2)
        if not np.all(np.isfinite(y)):
            return Y, k, None
        Y[:, k] = y
    frozen = FrozenSteps(np.array(Ws), None, np.array(FT), y0.copy(), step, n_out, substeps, "numpy") if store else None
    return Y, n_out, frozen


def _ros2_numpy_frozen(fs, Y0, frozen, gamma, stacked=None):
    """:func:`vehsim.vehicle.ode_compiled.ros2_grid_frozen` on the numpy engine, the copies in
    lockstep: ``fs[c]`` the right-hand side of copy ``c``, ``Y0`` its start (n, copies); the two
    solves of a step take every copy's right-hand side at once. ``stacked(t, Y)``, if given, is all
    copies' right-hand sides in one call (:func:`vehsim.vehicle.stacked.stacked_system`: column ``c``
    equal to ``fs[c]``'s), else each copy's is called in turn. Returns the states (copies, n, n_out)
    and each copy's good samples."""
    n, m = Y0.shape
    step, n_out, substeps = frozen.step, frozen.n_out, frozen.substeps
    h = step / substeps
    every = jacobian_every(substeps)
    Y = np.empty((m, n, n_out))
    Y[:, :, 0] = Y0.T
    good = np.full(m, n_out, np.int64)
    y = Y0.copy()
    F0, F1 = np.empty((n, m)), np.empty((n, m))
    w = -1
    for k in range(1, n_out):
        for j in range(substeps):
            t = (k - 1) * step + j * h
            s = (k - 1) * substeps + j
            if j % every == 0:
                w += 1
            W, ft = frozen.LU[w], frozen.FT[s][:, None]
            if stacked is None:
                for c, f in enumerate(fs):
                    F0[:, c] = f(t, y[:, c])
            else:
                F0 = stacked(t, y)
            k1 = np.linalg.solve(W, F0 + gamma * h * ft)
            yp = y + h * k1
            if stacked is None:
                for c, f in enumerate(fs):
                    F1[:, c] = f(t + h, yp[:, c])
            else:
                F1 = stacked(t + h, yp)
            k2 = np.linalg.solve(W, F1 - 2.0 * k1 - gamma * h * ft)
            y = y + h * (1.5 * k1 + 0.5 * k2)
        bad = ~np.all(np.isfinite(y), axis=0) & (good == n_out)
        good[bad] = k
        if np.all(good < n_out):
            break
        failed = good < n_out
        y[:, failed] = Y[failed, :, k - 1].T        # a failed copy is held at its last good state, unread
        Y[:, :, k] = y.T
    return Y, good


@dataclass
class FrozenSteps:
    """The step matrices of one fixed-grid replay, kept for its sensitivity copies
    (:func:`vehsim.vehicle.ode_compiled.ros2_grid_frozen`).

    ``LU[m]`` is the ``m``-th ``W = I - gamma h J`` of the replay (its LU factors with pivots ``PIV[m]``
    on the compiled engine; ``W`` itself and ``PIV`` None on numpy), ``FT[s]`` the time derivative
    of step ``s``; ``y0`` the replay's start and ``step``, ``n_out``, ``substeps`` its grid. A copy run
    with them is a sensitivity, never a replay of its own parameters (module docstring).
    """

    LU: np.ndarray
    PIV: np.ndarray | None
    FT: np.ndarray
    y0: np.ndarray
    step: float
    n_out: int
    substeps: int
    engine: str


def frozen_arrays(n: int, n_out: int, substeps: int):
    """Empty ``(LU, PIV, FT)`` for a compiled replay of ``n`` states that keeps its matrices
    (``ros2_grid(..., store=1)``): one ``W`` per Jacobian update (:func:`jacobian_every`), one ``f_t``
    per step."""
    steps = (n_out - 1) * substeps
    updates = (n_out - 1) * -(-substeps // jacobian_every(substeps))
    return np.zeros((max(updates, 1), n, n)), np.zeros((max(updates, 1), n), np.int64), np.zeros((max(steps, 1), n))


def ros2_compiled(loops, y0, P, step, n_out, substeps, store=False):
    """One compiled grid replay (``ros2_grid``): ``(Y, good, frozen)``, ``frozen`` the
    :class:`FrozenSteps` with ``store`` (None if not asked or the replay failed)."""
    n = y0.size
    Y = np.zeros((n, n_out))
    if store:
        LU, PIV, FT = frozen_arrays(n, n_out, substeps)
    else:
        LU, PIV, FT = _NOT_STORED.get(n) or _NOT_STORED.setdefault(
            n, (np.zeros((1, n, n)), np.zeros((1, n), np.int64), np.zeros((1, n))))
    good = int(loops["ros2_grid"](y0, P, step, n_out, substeps, jacobian_every(substeps), GAMMA, JAC_STEP, Y,
                                  int(store), LU, PIV, FT))
    frozen = FrozenSteps(LU, PIV, FT, y0.copy(), step, n_out, substeps, "numba") if store and good == n_out else None
    return Y, good, frozen


#: The (never written) matrix arrays of a compiled replay that does not keep them, per state size.
_NOT_STORED = {}


def ros2_compiled_copies(loops, frozen, P, serial: bool = False):
    """The sensitivity copies ``P[c]`` (rows) of the compiled replay that kept ``frozen``, in one
    call across the cores (``ros2_grid_frozen_batch``; one copy, or ``serial``: ``ros2_grid_frozen``
    per copy in the calling thread, without the GIL; the batch runs the same loop per copy, so the
    numbers are the same): states ``(copies, n, n_out)`` and each copy's good samples."""
    P = np.ascontiguousarray(P, np.float64)
    m, n = P.shape[0], frozen.y0.size
    Y = np.zeros((m, n, frozen.n_out))
    args = (frozen.step, frozen.n_out, frozen.substeps, jacobian_every(frozen.substeps), GAMMA, frozen.LU,
            frozen.PIV, frozen.FT)
    if m == 1 or serial:
        good = np.array([loops["ros2_grid_frozen"](frozen.y0, P[c], *args, Y[c]) for c in range(m)], np.int64)
    else:
        good = np.zeros(m, np.int64)
        loops["ros2_grid_frozen_batch"](np.ascontiguousarray(np.tile(frozen.y0, (m, 1))), P, *args, Y, good)
    return Y, good


_COMPILED_LOOP = []


def _ros2_compiled():  # pragma: no cover - kept for comparison (benchmarks); the replays use ode_compiled's
    """The same loop compiled with numba, calling the compiled right-hand side and Jacobian."""
    if _COMPILED_LOOP:
        return _COMPILED_LOOP[0]
    import numba  # lazy: numba only when the compiled grid is built

    @numba.njit(error_model="numpy")
    def loop(rhs, P, y0, step, n_out, substeps, gamma, jac_step):
        n = y0.shape[0]
        h = step / substeps
        Y = np.empty((n, n_out))
        y = y0.copy()
        Y[:, 0] = y
        f0 = np.empty(n)
        fh = np.empty(n)
        f1 = np.empty(n)
        J = np.empty((n, n))
        yp = np.empty(n)
        fp = np.empty(n)
        fm = np.empty(n)
        for k in range(1, n_out):
            for j in range(substeps):
                t = (k - 1) * step + j * h
                rhs(t, y, P, f0)
                rhs(t + 0.5 * h, y, P, fh)
                for c in range(n):            # central differences, as central_jacobian
                    hc = jac_step * max(abs(y[c]), 1.0)
                    yp[:] = y
                    yp[c] = y[c] + hc
                    rhs(t, yp, P, fp)
                    yp[c] = y[c] - hc
                    rhs(t, yp, P, fm)
                    for r in range(n):
                        J[r, c] = (fp[r] - fm[r]) / (2.0 * hc)
                W = np.eye(n) - gamma * h * J
                ft = (fh - f0) / (0.5 * h)
                k1 = np.linalg.solve(W, f0 + gamma * h * ft)
                rhs(t + h, y + h * k1, P, f1)
                k2 = np.linalg.solve(W, f1 - 2.0 * k1 - gamma * h * ft)
                y = y + h * (1.5 * k1 + 0.5 * k2)
            for i in range(n):
                if not np.isfinite(y[i]):
                    return Y, k
            Y[:, k] = y
        return Y, n_out
    _COMPILED_LOOP.append(loop)
    return loop


def grid_substeps(test) -> int:
    """Steps per input sample for ``test``: when a wheel is measured far from free rolling
    (``R_e omega / speed`` outside 0.7-1.3 while the car moves above 2 m/s: locked or spinning),
    or, without wheel speeds, when a wheel torque exceeds the static friction torque ``R_e F_z`` of
    mu = 1, the larger of :data:`LOCKED_SUBSTEPS` and :func:`brake_law_substeps` (the brake-law step
    only where a wheel leaves free rolling: a braked run that rolls keeps :data:`SUBSTEPS`); else
    :data:`SUBSTEPS`. Decided from the measurements alone, so the grid, and with it the smoothness
    of the replay in the parameters, does not depend on the parameters."""
    from ..measurements.vehicle_tests import WHEEL_SPEED_COLUMNS  # lazy: the vehicle engines load only when a replay runs
    v = test.vehicle
    speed = np.asarray(test.data["speed_mps"], float)
    moving = speed > 2.0
    columns = [c for c in WHEEL_SPEED_COLUMNS if c in test.data.columns]
    if columns and moving.any():
        ratio = np.array([v.wheel_radius_m * np.asarray(test.data[c], float)[moving] / speed[moving] for c in columns])
        off = bool(np.any((ratio < 0.7) | (ratio > 1.3)))
    elif test.torque is not None:
        limit = v.wheel_radius_m * np.asarray(v.static_wheel_loads_N, float)[:, None]
        off = bool(np.any(np.abs(test.torque) > limit))
    else:
        off = False
    return max(LOCKED_SUBSTEPS, brake_law_substeps(test)) if off else SUBSTEPS


def grid_outcome(good: int, n_out: int, step: float) -> tuple[bool, str]:
    """``(success, message)`` of a grid replay that kept ``good`` of its ``n_out`` samples (the loop
    stops at the first non-finite state)."""
    if good == n_out:
        return True, "fixed grid: integrated to the end"
    return False, f"fixed grid: non-finite state at t = {good * step:.4g} s"


def replay_on_grid(test, tire, *, engine: str = "auto", substeps: int | None = None):
    """Replay ``test`` with ``tire`` on the fixed ROS2 grid (module docstring), ``substeps`` steps
    per input sample (default :func:`grid_substeps`).

    Returns a :class:`~vehsim.vehicle.SimulationResult` on the output samples of the input grid
    (``attrs["engine"]`` and ``attrs["method"] = "ros2-grid"``); ``success`` is False with the
    time of the first non-finite state.
    """
    return replay_on_grid_kept(test, tire, engine=engine, substeps=substeps, keep=False)[0]


def replay_on_grid_kept(test, tire, *, engine: str = "auto", substeps: int | None = None, keep: bool = True):
    """:func:`replay_on_grid` and, with ``keep``, the replay's :class:`FrozenSteps` for its
    sensitivity copies (:func:`replay_copies_on_grid`; None if the replay failed): ``(result,
    frozen)``. Keeping the matrices changes no number of the replay."""
    from ..vehicle.simulate import finish_result, run_attrs  # lazy: the vehicle engines load only when a replay runs
    system, prepared, f, jac, name = _system(test, tire, engine)
    substeps = grid_substeps(test) if substeps is None else int(substeps)
    step = float(prepared.step_s)
    n_out = len(prepared.steer_rad)
    y0 = system.initial_state(prepared.initial_speed_mps)
    if name == "numba":
        # the compiled ROS2 loop (vehsim.vehicle.ode_compiled, shared by every model), given this module's rhs
        Y, good, frozen = ros2_compiled(f.loops, y0, f.arrays[0], step, n_out, substeps, store=keep)
    else:
        fast, batched = _numpy_fast_path(system, prepared, y0, step, n_out, substeps)
        f, jac = _numpy_rhs(fast)
        Y, good, frozen = _ros2_numpy(f, jac, y0, step, n_out, substeps, GAMMA, store=keep, batched=batched)
    ok, message = grid_outcome(good, n_out, step)
    Y = Y[:, :good]
    t_out = np.arange(good) * step
    attrs = run_attrs(prepared, test.vehicle, tire, None, "ros2-grid", step / substeps, 0.0)
    attrs["engine"] = name
    # on the compiled engine the body signals come from its derivatives at the samples (as simulate's)
    result = finish_result(system, prepared, t_out, Y, {}, ok, message, attrs, contributions=False,
                           rhs=f if name == "numba" else None)
    return result, frozen


def replay_copies_on_grid(test, tires, frozen: FrozenSteps, *, engine: str = "auto") -> list:
    """The sensitivity copies of ``test`` with each tire of ``tires``, integrated with the matrices
    ``frozen`` of a base replay of ``test`` (:func:`replay_on_grid_kept`, same engine): each copy is
    an order-2 integration of its own system on the base's grid, and ``(copy - base) / dp`` the
    derivative of the base's discrete scheme with its matrices held (module docstring,
    :func:`vehsim.vehicle.ode_compiled.ros2_grid_frozen`). One result per tire, ``attrs["method"] =
    "ros2-grid-copy"``: a sensitivity, not a replay of that tire (which differs from it by O(h^2)).
    On the compiled engine all copies run in one call across the cores when their tires share the
    base's generated module; on numpy in lockstep (one solve per stage for all copies)."""
    from ..vehicle.compiled import _pack  # lazy: the vehicle engines load only when a replay runs
    from ..vehicle.simulate import finish_result, run_attrs  # lazy: the vehicle engines load only when a replay runs
    tires = list(tires)
    setups = [_system(test, tire, engine) for tire in tires]
    names = {s[4] for s in setups}
    if names != {frozen.engine}:
        raise ValueError(f"sensitivity copies on the {'/'.join(sorted(names))} engine cannot use matrices kept by "
                         f"a {frozen.engine} replay: replay the base on the same engine")
    n_out, step = frozen.n_out, frozen.step
    if frozen.engine == "numba":
        f0 = setups[0][2]
        buffers = []
        for system, *_ in setups:
            reason, packed = _pack(system)
            if reason or packed[0] != f0.source:
                raise ValueError("sensitivity copies need tires of one structure (one generated module); "
                                 f"{reason or 'another module'}")
            buffers.append(packed[2][0])
        Y, good = ros2_compiled_copies(f0.loops, frozen, np.stack(buffers))
    else:
        Y0 = np.tile(frozen.y0[:, None], (1, len(tires)))
        stacked, how = _stacked_rhs([s[0] for s in setups], [s[1] for s in setups], Y0, frozen)
        Y, good = _ros2_numpy_frozen([s[2] for s in setups], Y0, frozen, GAMMA, stacked)
    from ..vehicle.batch import _CarSamples  # lazy: the vehicle engines load only when a replay runs
    results = []
    for k, ((system, prepared, f, _, name), tire) in enumerate(zip(setups, tires)):
        g = int(good[k])
        ok, message = grid_outcome(g, n_out, step)
        attrs = run_attrs(prepared, test.vehicle, tire, None, "ros2-grid-copy", step / frozen.substeps, 0.0)
        attrs["engine"] = name
        if name == "numpy":
            attrs["copy_evaluation"] = how
        rhs = _CarSamples(f.loops["samples_at"], buffers[k]) if name == "numba" else None
        results.append(finish_result(system, prepared, np.arange(g) * step, Y[k][:, :g], {}, ok, message, attrs,
                                     contributions=False, rhs=rhs))
    return results


def _probes(layout, Y0):
    """The states a stacked right-hand side is checked at: ``Y0`` (n, m) and ``Y0`` with the wheels
    braked (each column by another factor) and the car sliding sideways."""
    probe = Y0.copy()
    probe[layout.omega_slice] *= 0.8 + 0.05 * np.arange(Y0.shape[1])
    probe[layout.index("vy")] += 0.3
    return Y0, probe


def _grid_times(step, n_out, substeps, offsets):
    """Every time the numpy grid loops evaluate the right-hand side at: ``t + o`` for each step's
    ``t = (k - 1) step + j h`` (the loops' own expression, so the floats are the same) and each
    offset ``o`` of ``offsets`` (0, ``h / 2``, ``h`` in :func:`_ros2_numpy`; 0 and ``h`` for copies)."""
    h = step / substeps
    times = []
    for k in range(1, n_out):
        for j in range(substeps):
            t = (k - 1) * step + j * h
            times.extend([t] + [t + o for o in offsets])
    return times


def _probe_times(step, n_out, substeps):
    """Two step times of the grid for the checks: the first step, and the last step of the sample at
    two thirds of the run (a few evaluations each: the checks cost ~2 % of a short replay)."""
    h = step / substeps
    return [0.0, (max(1, 2 * n_out // 3) - 1) * step + (substeps - 1) * h]


def _tabulated(system, prepared, times):
    """``system`` with its replay inputs tabulated at ``times``
    (:class:`~vehsim.measurements.replay.TabulatedInputs`), or ``system`` itself when the manoeuvre
    is not a plain :class:`~vehsim.measurements.replay.ReplayInputs`."""
    from ..measurements.replay import ReplayInputs, TabulatedInputs  # lazy: the vehicle engines load only when a replay runs
    if type(prepared) is not ReplayInputs or system.maneuver is not prepared:
        return system
    return system.with_maneuver(TabulatedInputs(prepared, times))


def _numpy_fast_path(system, prepared, y0, step, n_out, substeps):
    """``(fast, batched)`` for a numpy grid replay (:func:`_ros2_numpy`): ``fast`` the system with its
    inputs tabulated at the loop's times (:func:`_tabulated`) and ``batched(times, Y)`` its
    right-hand side at every column of ``Y`` (n, k) and its time in one call (time an array), for a
    step's ``f0`` and ``f_t`` (and the Jacobian's states where it is updated). The same elementwise
    operations on the same numbers, so the replay is unchanged; used only if ``fast``'s batched and
    single evaluations equal ``system``'s own exactly at the probe states (:func:`_probes`) and
    times (:func:`_probe_times`), else ``(system, None)``: the plain loop."""
    h = step / substeps
    fast = _tabulated(system, prepared, _grid_times(step, n_out, substeps, (0.5 * h, h)))
    evaluate, own = fast.evaluate, system.evaluate

    def batched(times, Y):
        return evaluate(np.array(times), Y)

    n = y0.size
    try:
        with np.errstate(all="ignore"):
            for y in _probes(system.layout, y0[:, None]):
                y = y[:, 0]
                states, _ = _jacobian_states(y)
                for t in _probe_times(step, n_out, substeps):
                    F, _ = _step_evaluations(batched, t, y, h, jacobian=True)
                    P, _ = _step_evaluations(batched, t, y, h, jacobian=False)
                    f0, fh = own(t, y), own(t + 0.5 * h, y)
                    if not (F.shape == (n, n + 2) and np.array_equal(F[:, :n], own(t, states))
                            and np.array_equal(F[:, n], f0) and np.array_equal(F[:, n + 1], fh)
                            and np.array_equal(P[:, 0], f0) and np.array_equal(P[:, 1], fh)
                            and np.array_equal(evaluate(t + h, y), own(t + h, y))):
                        return system, None
    except (ValueError, TypeError, IndexError):
        return system, None
    return fast, batched


#: How the numpy engine evaluated its sensitivity copies (:func:`replay_copies_on_grid`): ``"stacked"``
#: (one right-hand-side call for all copies of a run) or ``"per-copy"`` (one call per copy: a single
#: copy, or copies that :func:`vehsim.vehicle.stacked.stacked_system` refused), counted per call.
COPY_EVALUATIONS = {"stacked": 0, "per-copy": 0}


def _stacked_rhs(systems, prepared, Y0, frozen):
    """``(rhs, how)``: the copies' right-hand sides in one call, with the inputs tabulated at the
    grid's times (:func:`_tabulated`), and ``"stacked"`` when
    :func:`~vehsim.vehicle.stacked.stacked_system` stacks them and the result reproduces each copy's
    own exactly at the probe states (:func:`_probes`: the start, and the start with the wheels
    braked and sliding sideways) and times (:func:`_probe_times`, and one step later); else ``(None,
    "per-copy: reason")``. Counted in :data:`COPY_EVALUATIONS`."""
    from ..vehicle.stacked import stack_matches, stacked_system  # lazy: the vehicle engines load only when a replay runs
    stacked, reason = (None, "one copy") if len(systems) < 2 else stacked_system(systems)
    if stacked is not None:
        step, n_out, substeps = frozen.step, frozen.n_out, frozen.substeps
        h = step / substeps
        stacked = _tabulated(stacked, prepared[0], _grid_times(step, n_out, substeps, (h,)))
        times = [u for t in _probe_times(step, n_out, substeps) for u in (t, t + h)]
        if not all(stack_matches(stacked, systems, t, Y) for t in times for Y in _probes(stacked.layout, Y0)):
            stacked, reason = None, "the stacked right-hand side differs from a copy's own"
    if stacked is None:
        COPY_EVALUATIONS["per-copy"] += 1
        return None, f"per-copy: {reason}"
    COPY_EVALUATIONS["stacked"] += 1
    return stacked.evaluate, "stacked"


def replay_many_on_grid(test, tires, *, engine: str = "auto", substeps: int | None = None) -> list:
    """:func:`replay_on_grid` of ``test`` for each tire of ``tires`` (e.g. the parameter copies of a
    forward-difference sensitivity), on the compiled engine in one call across the cores when the
    tires differ only in their numbers (one generated module, one parameter buffer per tire:
    :func:`vehsim.vehicle.ode_compiled.ros2_grid_batch`). Each result is bit-identical to that
    tire's own :func:`replay_on_grid` (same grid, same operations), so the sensitivities keep its
    noise; otherwise (numpy, or tires of different structure) the replays run one by one."""
    from ..vehicle.compiled import _pack  # lazy: the vehicle engines load only when a replay runs
    from ..vehicle.simulate import finish_result, run_attrs  # lazy: the vehicle engines load only when a replay runs
    tires = list(tires)
    if len(tires) < 2 or engine == "numpy":
        return [replay_on_grid(test, tire, engine=engine, substeps=substeps) for tire in tires]
    first = _system(test, tires[0], engine)
    system0, prepared0, f0, _, name = first
    if name != "numba":
        return [replay_on_grid(test, tire, engine=engine, substeps=substeps) for tire in tires]
    setups, buffers = [first], [f0.arrays[0]]
    for tire in tires[1:]:
        setup = _system_parts(test, tire)
        reason, packed = _pack(setup[0])
        if reason or packed[0] != f0.source or packed[2][0].size != f0.arrays[0].size:
            return [replay_on_grid(test, tire, engine=engine, substeps=substeps) for tire in tires]
        setups.append(setup + (f0, None, name))
        buffers.append(packed[2][0])
    substeps = grid_substeps(test) if substeps is None else int(substeps)
    step = float(prepared0.step_s)
    n_out = len(prepared0.steer_rad)
    Y0 = np.ascontiguousarray(np.stack([s[0].initial_state(s[1].initial_speed_mps) for s in setups]))
    Y = np.zeros((len(tires), Y0.shape[1], n_out))
    good = np.zeros(len(tires), np.int64)
    P = np.ascontiguousarray(np.stack(buffers))
    f0.loops["ros2_grid_batch"](Y0, P, step, n_out, substeps, jacobian_every(substeps), GAMMA, JAC_STEP, Y, good)
    from ..vehicle.batch import _CarSamples  # lazy: the vehicle engines load only when a replay runs
    results = []
    for (system, prepared, *_), tire, Yc, g, row in zip(setups, tires, Y, good, P):
        g = int(g)
        ok, message = grid_outcome(g, n_out, step)
        attrs = run_attrs(prepared, test.vehicle, tire, None, "ros2-grid", step / substeps, 0.0)
        attrs["engine"] = name
        results.append(finish_result(system, prepared, np.arange(g) * step, Yc[:, :g], {}, ok, message, attrs,
                                     contributions=False, rhs=_CarSamples(f0.loops["samples_at"], row)))
    return results


def _system_parts(test, tire):
    """``(system, prepared)`` of ``test`` with ``tire`` (numpy objects only, no compile)."""
    from ..vehicle.road import resolve_road  # lazy: the vehicle engines load only when a replay runs
    from ..vehicle.two_track import TwoTrackSystem  # lazy: the vehicle engines load only when a replay runs
    resolved = resolve_road(None, tire)
    prepared = test.maneuver.prepare(test.vehicle, resolved)
    return TwoTrackSystem(test.vehicle, resolved, prepared), prepared
