"""One adapter for the optimisers: nlopt L-BFGS (default) and MMA, scipy L-BFGS-B.

This is the only module that knows nlopt or scipy.optimize. Objectives have the house
shape ``value, grad = fun(x)`` and never know who calls them.

nlopt's traps, and what we do about them:

* An exception raised inside the objective (including ``KeyboardInterrupt`` from
  Ctrl-C) is swallowed by nlopt's L-BFGS, or turned into an nlopt exception that is
  not the original. We catch it in the callback, stop nlopt, and re-raise the original
  exception, with its traceback, after ``optimize`` returns.
* A NaN or infinite value is not a number to minimise: it stops the run with a
  ``FloatingPointError`` naming the evaluation.
* nlopt may end on a negative code (round-off limited, forced stop) after finding good
  points: we keep the best point seen, whatever the code, and record the code.
* A run that never moved from the start is not reported as converged.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .._validate import as_choice

__all__ = ["OptimizeResult", "Constraint", "minimize", "NLOPT_CODES", "METHODS"]

NLOPT_CODES = {
    1: "success",
    2: "stopval reached",
    3: "ftol reached",
    4: "xtol reached",
    5: "maxeval reached",
    6: "maxtime reached",
    -1: "failure",
    -2: "invalid arguments",
    -3: "out of memory",
    -4: "roundoff limited",
    -5: "forced stop",
}
METHODS = ("lbfgs", "mma", "scipy")


@dataclass
class Constraint:
    """An inequality constraint ``c(x) <= 0`` given as ``value, grad = fun(x)``."""

    fun: Callable
    name: str = "constraint"
    tol: float = 1e-6


@dataclass
class OptimizeResult:
    """What an optimisation run did; the first six fields are scipy's ``OptimizeResult``'s.

    Attributes
    ----------
    x : ndarray
        The best point seen (feasible, when constraints are given).
    fun : float
    nfev : int
        Objective evaluations.
    status : int
        The optimiser's code (nlopt's; :data:`NLOPT_CODES` names them).
    success : bool
        Stopped by its tolerance, not by the evaluation budget or an error.
    message : str
    """

    x: np.ndarray
    fun: float
    nfev: int
    status: int
    success: bool
    message: str
    method: str
    seconds: float
    history: list = field(default_factory=list)
    constraint_values: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "fun": float(self.fun),
            "n_evals": int(self.nfev),
            "code": int(self.status),
            "message": self.message,
            "converged": bool(self.success),
            "method": self.method,
            "seconds": round(self.seconds, 3),
            "constraints": {k: float(v) for k, v in self.constraint_values.items()},
        }


class _Tracker:
    """Wraps an objective: records evaluations, the best point, and any exception."""

    def __init__(self, fun, progress=None, constraints=()):
        self.fun = fun
        self.progress = progress
        self.constraints = constraints
        self.n = 0
        self.best_f = math.inf
        self.best_x = None
        self.error: BaseException | None = None
        self.history: list = []

    def feasible(self, x) -> bool:
        return all(float(c.fun(x)[0]) <= c.tol for c in self.constraints)

    def __call__(self, x):
        x = np.array(x, dtype=np.float64)
        f, g = self.fun(x)
        f = float(f)
        g = np.asarray(g, dtype=np.float64)
        self.n += 1
        if not math.isfinite(f) or not np.all(np.isfinite(g)):
            raise FloatingPointError(f"objective returned a non-finite value or gradient at evaluation {self.n} (value {f})")
        if g.shape != x.shape:
            raise ValueError(f"objective: gradient has shape {g.shape}, expected {x.shape}")
        self.history.append(f)
        if f < self.best_f and (not self.constraints or self.feasible(x)):
            self.best_f, self.best_x = f, x.copy()
        if self.progress is not None:
            self.progress.update(1)
            self.progress.set_postfix_str(f"f={f:.5g}", refresh=False)
        return f, g


def _nlopt_run(tracker, x0, method, maxeval, ftol_rel, xtol_rel, lower, upper, constraints, maxtime):
    import nlopt

    alg = nlopt.LD_LBFGS if method == "lbfgs" else nlopt.LD_MMA
    opt = nlopt.opt(alg, x0.size)

    def objective(x, grad):
        if tracker.error is not None:
            raise nlopt.ForcedStop("stopping after an earlier error")
        try:
            f, g = tracker(x)
        except BaseException as exc:  # includes KeyboardInterrupt
            tracker.error = exc
            opt.force_stop()
            return float("nan")
        if grad.size:
            grad[:] = g
        return f

    opt.set_min_objective(objective)
    opt.set_maxeval(int(maxeval))
    if ftol_rel:
        opt.set_ftol_rel(ftol_rel)
    if xtol_rel:
        opt.set_xtol_rel(xtol_rel)
    if maxtime:
        opt.set_maxtime(float(maxtime))
    if lower is not None:
        opt.set_lower_bounds(np.asarray(lower, float))
    if upper is not None:
        opt.set_upper_bounds(np.asarray(upper, float))
    for c in constraints:
        def cfun(x, grad, c=c):
            if tracker.error is not None:
                return 0.0
            try:
                v, g = c.fun(np.array(x))
            except BaseException as exc:
                tracker.error = exc
                opt.force_stop()
                return 0.0
            if grad.size:
                grad[:] = np.asarray(g, float)
            return float(v)

        opt.add_inequality_constraint(cfun, c.tol)
    code = None
    try:
        opt.optimize(np.array(x0, dtype=np.float64))
        code = opt.last_optimize_result()
    except BaseException as exc:  # nlopt raises on negative codes, or re-raises ours mangled
        if tracker.error is None and not _is_nlopt_exception(exc):
            raise
        code = opt.last_optimize_result()
    if tracker.error is not None:
        raise tracker.error
    return int(code) if code is not None else -1


def _is_nlopt_exception(exc) -> bool:
    import nlopt

    return isinstance(exc, (nlopt.ForcedStop, nlopt.RoundoffLimited)) or type(exc).__module__.startswith("nlopt")


def _scipy_run(tracker, x0, maxeval, ftol_rel, lower, upper):
    from scipy.optimize import minimize as sp_min

    bounds = None
    if lower is not None or upper is not None:
        lo = np.full(x0.size, -np.inf) if lower is None else np.asarray(lower, float)
        hi = np.full(x0.size, np.inf) if upper is None else np.asarray(upper, float)
        bounds = list(zip(lo, hi))
    res = sp_min(tracker, x0, jac=True, method="L-BFGS-B", bounds=bounds,
                 options={"maxfun": int(maxeval), "maxiter": int(maxeval), "ftol": ftol_rel or 1e-9})
    return 1 if res.success else -1, str(res.message)


def minimize(
    fun,
    x0,
    method: str = "lbfgs",
    maxeval: int = 200,
    ftol_rel: float = 1e-7,
    xtol_rel: float = 1e-8,
    lower=None,
    upper=None,
    constraints=(),
    maxtime: float | None = None,
    progress: bool | str = False,
) -> OptimizeResult:
    """Minimise ``fun(x) -> (value, grad)``.

    Parameters
    ----------
    fun : callable
    x0 : (n,) array_like
    method : {"lbfgs", "mma", "scipy"}
        nlopt ``LD_LBFGS``, nlopt ``LD_MMA`` (supports ``constraints``), or scipy
        ``L-BFGS-B`` (bounds only).
    maxeval : int
        Largest number of objective evaluations.
    ftol_rel, xtol_rel : float
        Relative tolerances on the value and on ``x``.
    lower, upper : (n,) array_like, optional
        Bounds.
    constraints : sequence of Constraint
        Inequalities ``c(x) <= 0``; MMA only.
    maxtime : float, optional
        Wall-clock limit in seconds (nlopt).
    progress : bool or str
        Show a tqdm progress bar (a string is its label).

    Returns
    -------
    OptimizeResult
        ``x`` is the best point seen (feasible, when constraints are given).
    """
    as_choice(method, "method", METHODS)
    constraints = list(constraints)
    if constraints and method != "mma":
        raise ValueError(f"constraints: only method 'mma' takes real constraints; got method {method!r}")
    x0 = np.array(x0, dtype=np.float64).ravel()
    if not np.all(np.isfinite(x0)):
        raise ValueError("x0: expected finite starting values")
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=int(maxeval), desc=progress if isinstance(progress, str) else method, leave=False)
    tracker = _Tracker(fun, bar, constraints)
    t0 = time.perf_counter()
    try:
        if method == "scipy":
            code, message = _scipy_run(tracker, x0, maxeval, ftol_rel, lower, upper)
        else:
            code = _nlopt_run(tracker, x0, method, maxeval, ftol_rel, xtol_rel, lower, upper, constraints, maxtime)
            message = NLOPT_CODES.get(code, f"nlopt code {code}")
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - t0
    if tracker.best_x is None:
        if tracker.n == 0:
            raise RuntimeError(f"{method}: the optimiser never evaluated the objective (code {code}: {message})")
        raise RuntimeError(f"{method}: no feasible point was found in {tracker.n} evaluations (code {code}: {message})")
    x = tracker.best_x
    moved = not np.array_equal(x, x0)
    converged = code > 0 and code != 5 and code != 6 and moved
    if not moved:
        message += "; the best point is the start (nothing improved)"
    cvals = {c.name: float(c.fun(x)[0]) for c in constraints}
    return OptimizeResult(x=x, fun=tracker.best_f, nfev=tracker.n, status=code, success=bool(converged),
                          message=message, method=method, seconds=seconds, history=tracker.history,
                          constraint_values=cvals)
