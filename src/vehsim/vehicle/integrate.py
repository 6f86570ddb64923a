r"""The integration step of :func:`~vehsim.vehicle.simulate`, the same for both engines.

``method`` is one of the engines' own loop methods, one of scipy's ``solve_ivp`` methods or ``"odeint"``:

* ``"bdf"`` (:data:`DEFAULT_METHOD`) and ``"rodas4"``: :mod:`vehsim.vehicle.ode_compiled`, the
  integration loop compiled once for every model and handed the compiled right-hand side (no Python
  per step or evaluation), or run as Python around the numpy right-hand side (the same source);
  output samples on the method's dense output, terminal events located on it;

* ``solve_ivp`` methods run as scipy documents them. BDF and Radau are called with
  ``vectorized=True`` and form their Jacobian with scipy's own adaptive finite differences
  (``num_jac``) from the right-hand side (both engines accept ``(n, k)`` states); LSODA gets the
  right-hand side's ``jac``, a forward-difference Jacobian with the step
  ``sqrt(eps) max(|y_j|, 1e-3)`` (one vectorised call on numpy, a compiled loop on numba). Either
  way the two engines hand the solver the same matrices up to rounding;
* ``"odeint"``: the same Fortran LSODA (ODEPACK) run through :func:`scipy.integrate.odeint`, whose
  integration loop and output interpolation stay in Fortran. ``solve_ivp``'s LSODA returns to Python
  after every step (~15 us of bookkeeping per step, several times a compiled right-hand side), so
  with the numba engine ``"odeint"`` is the fast loop. Same tolerances; its steps differ from
  ``solve_ivp``'s LSODA only near the end (``solve_ivp`` stops exactly at ``t_span[1]``), so the
  results agree within the tolerance (``tests/test_compiled.py``). It cannot locate events: a
  manoeuvre with events (a braking stop) needs a ``solve_ivp`` method. If odeint reports a
  failure, the run is repeated with ``solve_ivp``'s LSODA, which reports the failure with its
  partial solution.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.integrate import odeint, solve_ivp
from scipy.optimize import OptimizeResult

from .laws import fd_quotient_law, fd_step_law

__all__ = ["METHODS", "DEFAULT_METHOD", "JAC_METHODS", "VECTORIZED_METHODS", "integrate", "RightHandSide", "fd_jacobian"]

#: Accepted ``method`` values.
METHODS = ("rodas4", "bdf", "RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA", "odeint")
#: Methods of the engine's own loop (:mod:`vehsim.vehicle.ode_compiled`) -> its function prefix.
LOOP_METHODS = {"rodas4": "rodas", "bdf": "bdf"}
#: The method :func:`~vehsim.vehicle.simulate` uses unless told otherwise (both engines).
DEFAULT_METHOD = "bdf"
#: Methods given the right-hand side's ``jac``.
JAC_METHODS = ("LSODA", "odeint")
#: Methods that build their Jacobian from vectorised calls (scipy's ``num_jac``).
VECTORIZED_METHODS = ("Radau", "BDF")


def fd_jacobian(fun, t, y, f0=None):
    """Forward-difference Jacobian of a vectorised ``fun(t, y)`` in one call, with the compiled
    engine's laws (:func:`~vehsim.vehicle.laws.fd_step_law`, :func:`~vehsim.vehicle.laws.fd_quotient_law`),
    so both engines hand the solver the same Jacobian."""
    y = np.asarray(y, float)
    if f0 is None:
        f0 = fun(t, y)
    yp, h = fd_step_law(y)
    Y = np.repeat(y[:, None], y.size, axis=1)
    np.fill_diagonal(Y, yp)             # column j: y with y_j stepped, as the compiled loop
    return fd_quotient_law(fun(t, Y), f0[:, None], h)


class RightHandSide:
    """The one wrapper every integration calls: single cars on either engine and batches of cars.

    ``evaluate(t, y) -> (dy, finite)`` gives the derivative of states ``y`` of shape (n,) or (n, k)
    (columns: states, as scipy's vectorised calls and the finite-difference Jacobian make them)
    and whether it is finite (``None``: check here). A non-finite derivative, or a ValueError,
    FloatingPointError or ZeroDivisionError inside the model, turns into a NaN derivative (the
    solver then fails cleanly and keeps its partial solution) and is recorded in :attr:`problem`
    as ``(t, y, text, rows)``, ``rows`` the indices of ``y`` whose derivative was not finite (None
    after an exception). :attr:`nfev` and :attr:`njev` count the calls.

    ``jacobian(t, y) -> (J, finite)`` (optional) gives ``d(dy/dt)/dy``; without it :meth:`jac` is the
    forward difference :func:`fd_jacobian` of this right-hand side (both
    use the same laws, :func:`~vehsim.vehicle.laws.fd_step_law`).
    """

    def __init__(self, evaluate=None, jacobian=None):
        if evaluate is not None:
            self.evaluate = evaluate
        if jacobian is not None:
            self.jacobian = jacobian
        self.problem = None
        self.nfev = 0
        self.njev = 0

    def evaluate(self, t, y):  # pragma: no cover - given to __init__ or defined by a subclass
        raise NotImplementedError

    jacobian = None

    def own_loop(self, events, method="rodas"):
        """``(<method>_solve, P)``: :func:`vehsim.vehicle.ode_compiled.bdf_solve` or ``rodas_solve``
        (``method`` its prefix, :data:`LOOP_METHODS`) run as Python on this right-hand side and its
        Jacobian (the numpy engine; the compiled one overrides this), the events ``events``
        (callables ``e(t, y)``) as its ``events_jit``."""
        from .ode_compiled import python_loop  # lazy: only for the loop methods

        def rhs(t, y, P, dy):
            dy[:] = self(t, y)
            return self.problem is None

        def jac(t, y, f0, P, J):
            J[:] = self.jac(t, y)
            return self.problem is None

        def values(t, y, P, g):
            for k, event in enumerate(events):
                g[k] = event(t, y)
            return True
        return python_loop(rhs, jac, values)[f"{method}_solve"], np.zeros(0)

    def _record(self, t, y, text, rows=None):
        if self.problem is None:
            self.problem = (float(t), np.array(y, copy=True), text, rows)

    def __call__(self, t, y):
        self.nfev += 1
        try:
            dy, finite = self.evaluate(t, y)
        except (ValueError, FloatingPointError, ZeroDivisionError) as exc:
            self._record(t, y, f"{type(exc).__name__}: {exc}")
            return np.full(np.shape(y), np.nan)
        if finite is None:
            finite = bool(np.all(np.isfinite(dy)))
        if not finite:
            bad = ~np.isfinite(dy)
            self._record(t, y, "non-finite derivative", np.flatnonzero(bad.any(axis=1) if bad.ndim == 2 else bad))
            return np.full(np.shape(y), np.nan)
        return dy

    def jac(self, t, y):
        """``d(dy/dt)/dy``, shape (n, n) (NaN, and recorded, where it is not finite)."""
        self.njev += 1
        if self.jacobian is None:
            return fd_jacobian(self, t, y)
        J, finite = self.jacobian(t, y)
        if not finite:
            self._record(t, y, "non-finite Jacobian")
            J[:] = np.nan
        return J


def integrate(rhs, t_span, y0, method, t_eval, events=None, rtol=1e-3, atol=1e-6, max_step=np.inf, *,
              jac_sparsity=None, band=None):
    """Integrate ``rhs(t, y)`` (a :class:`RightHandSide`) like ``solve_ivp``.

    Parameters
    ----------
    rhs : RightHandSide
        The engine's right-hand side (one car, or a batch of cars).
    t_span, y0, t_eval, events, rtol, atol, max_step
        As for :func:`scipy.integrate.solve_ivp` (``max_step`` is odeint's ``hmax``): the largest
        step, so that the solver cannot step over a short input (a steer pulse after straight
        running, where its steps have grown to seconds) without seeing it.
    method : str
        One of :data:`METHODS`.
    jac_sparsity : sparse matrix, optional
        BDF/Radau: the Jacobian's sparsity for scipy's finite differences (a batch's blocks).
    band : (int, int), optional
        LSODA: the Jacobian's ``(lband, uband)``; LSODA then forms it by finite differences itself
        (a batch's band) instead of calling ``rhs.jac``.

    Returns
    -------
    OptimizeResult
        As ``solve_ivp`` returns it (``t, y, t_events, y_events, success, message, nfev``).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method in LOOP_METHODS:
        return _own_loop(rhs, t_span, y0, t_eval, events or (), rtol, atol, max_step, method)
    if method == "odeint":
        if events:
            raise ValueError("method='odeint' cannot locate the manoeuvre's events (e.g. standstill); use "
                             "method='LSODA' (the same solver through solve_ivp)")
        result = _odeint(rhs, t_span, y0, t_eval, rtol, atol, max_step)
        if result is not None:
            return result
        method = "LSODA"
    options = {"jac": rhs.jac} if method in JAC_METHODS else {"vectorized": True} if method in VECTORIZED_METHODS else {}
    if band is not None and method == "LSODA":
        options = {"lband": int(band[0]), "uband": int(band[1])}
    if jac_sparsity is not None and method in VECTORIZED_METHODS:
        options["jac_sparsity"] = jac_sparsity
    if np.isfinite(max_step):
        options["max_step"] = float(max_step)
    return solve_ivp(rhs, t_span, y0, method=method, t_eval=t_eval, events=events, rtol=rtol, atol=atol, **options)


def _odeint(rhs, t_span, y0, t_eval, rtol, atol, max_step=np.inf):
    """odeint's LSODA over ``t_eval`` (which must start at ``t_span[0]``); None if it failed."""
    t_eval = np.asarray(t_eval, float)
    if len(t_eval) < 2 or t_eval[0] != t_span[0]:
        raise ValueError("method='odeint' needs output times starting at the initial time")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        Y, info = odeint(rhs, y0, t_eval, Dfun=rhs.jac, rtol=rtol, atol=atol, full_output=True, tfirst=True,
                         hmax=float(max_step) if np.isfinite(max_step) else 0.0)
    if info["message"] == "Integration successful." and rhs.problem is None and np.all(np.isfinite(Y)):
        rhs.nfev = int(info["nfe"][-1])
        return OptimizeResult(t=t_eval, y=np.ascontiguousarray(Y.T), sol=None, t_events=None, y_events=None,
                              nfev=rhs.nfev, njev=int(info["nje"][-1]), nlu=0, status=0, success=True,
                              message="The solver successfully reached the end of the integration interval.")
    rhs.problem, rhs.nfev = None, 0
    return None


def _own_loop(rhs, t_span, y0, t_eval, events, rtol, atol, max_step, method):
    """``method`` (one of :data:`LOOP_METHODS`: BDF or RODAS4, :mod:`vehsim.vehicle.ode_compiled`) in
    the right-hand side's own loop, the result shaped as ``solve_ivp``'s (terminal events only, as the
    manoeuvres have)."""
    if any(not getattr(e, "terminal", False) for e in events):
        raise ValueError(f"method={method!r} locates terminal events only; use a solve_ivp method for this manoeuvre")
    if t_eval is None:
        raise ValueError(f"method={method!r}: give the output times t_eval (the loop samples its dense output there)")
    solve, P = rhs.own_loop(events, LOOP_METHODS[method])
    t_eval = np.ascontiguousarray(t_eval, np.float64)
    y0 = np.ascontiguousarray(y0, np.float64)
    n = y0.size
    Y = np.zeros((n, t_eval.size))
    y_event = np.zeros(n)
    info = np.zeros(8)
    directions = np.array([float(getattr(e, "direction", 0.0)) for e in events], np.float64)
    with np.errstate(all="ignore"):
        solve(float(t_span[0]), float(t_span[1]), y0, P, t_eval, float(rtol), float(atol),
              float(max_step) if np.isfinite(max_step) else float(t_span[1] - t_span[0]), directions, Y, y_event, info)
    return loop_result(info, t_eval, Y, y_event, len(events), rhs)


def loop_result(info, t_eval, Y, y_event, n_events, rhs=None):
    """``solve_ivp``-shaped result of one :func:`~vehsim.vehicle.ode_compiled.bdf_solve` or
    ``rodas_solve`` run (its ``info`` row, :data:`~vehsim.vehicle.ode_compiled.INFO_FIELDS`)."""
    status, count, event = int(info[0]), int(info[1]), int(info[7])
    t_events = [np.zeros(0) for _ in range(n_events)]
    y_events = [np.zeros((0, Y.shape[0])) for _ in range(n_events)]
    if status == 1:
        t_events[event] = np.array([info[6]])
        y_events[event] = y_event[None, :].copy()
        message = "A termination event occurred."
    elif status == 0:
        message = "The solver successfully reached the end of the integration interval."
    elif status == -2:
        message = (f"non-finite Jacobian of the right-hand side at the start (t = {info[6]:.6g} s): check the "
                   "initial state and the parameters")
    else:
        message = f"Required step size is less than spacing between numbers (at t = {info[6]:.6g} s)."
    if rhs is not None:
        rhs.nfev = int(info[2])
        rhs.njev = int(info[3])
    return OptimizeResult(t=t_eval[:count].copy(), y=Y[:, :count].copy(), sol=None, t_events=t_events,
                          y_events=y_events, nfev=int(info[2]), njev=int(info[3]), nlu=int(info[4] + info[5]),
                          status=status if status >= 0 else -1, success=status >= 0, message=message,
                          steps=int(info[4]), rejected=int(info[5]))
