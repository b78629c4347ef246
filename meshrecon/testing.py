"""Gradient-check harness: is an analytic gradient (or VJP) right, and by how much?

This is a public tool, meant for tests and for notebooks alike. It reports numbers:

* directional checks: relative error between ``<g, d>`` and a Richardson-extrapolated
  central difference of ``f`` along seeded random directions ``d``;
* a full per-coordinate check for small problems;
* a Taylor-remainder test: ``r(h) = |f(x + h d) - f(x) - h <g, d>|`` must fall as
  ``O(h^2)``, i.e. by about 4x each time ``h`` halves (slope ~2 in log2 units). A wrong
  gradient leaves an ``O(h)`` remainder (slope ~1).

Steps are relative to the problem scale (root-mean-square of ``x``), so the same call
works for coordinates in micrometres or metres.

Examples
--------
>>> import numpy as np
>>> from meshrecon.testing import check_gradient
>>> rep = check_gradient(lambda x: (np.sum(x**3), 3 * x**2), np.linspace(1, 2, 6))
>>> rep.passed
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

__all__ = ["GradientCheckReport", "check_gradient", "check_vjp"]

_EPS = np.finfo(float).eps


@dataclass
class GradientCheckReport:
    """Numbers from one gradient check; ``passed`` summarises them against ``rtol``."""

    name: str
    size: int
    scale: float
    step: float
    value: float
    directional_rel_errors: np.ndarray
    coordinate_max_rel_error: float | None
    taylor_steps: np.ndarray
    taylor_remainders: np.ndarray
    taylor_slopes: np.ndarray
    taylor_linear: bool
    rtol: float
    slope_range: tuple[float, float]
    failures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def max_rel_error(self) -> float:
        errs = list(self.directional_rel_errors)
        if self.coordinate_max_rel_error is not None:
            errs.append(self.coordinate_max_rel_error)
        return float(max(errs)) if errs else 0.0

    @property
    def taylor_slope(self) -> float:
        """Median of the Taylor slopes above round-off (nan when the function is linear)."""
        s = self.taylor_slopes[np.isfinite(self.taylor_slopes)]
        return float(np.median(s)) if s.size else float("nan")

    def raise_if_failed(self) -> None:
        """Raise ``AssertionError`` with the full report when the check failed."""
        if not self.passed:
            raise AssertionError(str(self))

    def __str__(self) -> str:
        lines = [
            f"gradient check {self.name or ''}: {'PASSED' if self.passed else 'FAILED'}",
            f"  size {self.size}, scale {self.scale:.3g}, step {self.step:.3g}, value {self.value:.6g}",
            "  directional relative errors: "
            + ", ".join(f"{e:.2e}" for e in self.directional_rel_errors)
            + f" (rtol {self.rtol:.1e})",
        ]
        if self.coordinate_max_rel_error is not None:
            lines.append(f"  per-coordinate max relative error: {self.coordinate_max_rel_error:.2e}")
        if self.taylor_linear:
            lines.append("  Taylor remainder at round-off for every step: the function is linear along d")
        else:
            lines.append(
                "  Taylor slopes (log2 of remainder ratio, want ~2): "
                + ", ".join("-" if not np.isfinite(s) else f"{s:.2f}" for s in self.taylor_slopes)
            )
        lines += [f"  failure: {f}" for f in self.failures]
        return "\n".join(lines)


def _scale_of(x: np.ndarray) -> float:
    s = float(np.sqrt(np.mean(x * x))) if x.size else 0.0
    return s if s > 0 and np.isfinite(s) else 1.0


def check_gradient(
    fun: Callable[[np.ndarray], tuple[float, np.ndarray]],
    x,
    *,
    n_directions: int = 6,
    seed: int = 0,
    rtol: float = 1e-6,
    rel_step: float = 1e-4,
    full: bool | None = None,
    full_max_size: int = 400,
    taylor_rel_step: float = 1e-2,
    taylor_halvings: int = 7,
    slope_range: tuple[float, float] = (1.75, np.inf),
    name: str = "",
    scale=None,
) -> GradientCheckReport:
    """Check ``fun(x) -> (value, grad)`` against finite differences.

    Parameters
    ----------
    fun : callable
        Returns a scalar value and a gradient of the same shape as ``x``.
    x : array_like
        The point of the check (any shape; float64).
    n_directions : int
        Number of seeded random directions.
    seed : int
        Seed of the directions.
    rtol : float
        Largest accepted relative error.
    rel_step : float
        Central-difference step as a fraction of the scale (RMS of ``x``).
    full : bool, optional
        Per-coordinate check; default: when ``x.size <= full_max_size``.
    taylor_rel_step : float
        Largest Taylor step, as a fraction of the scale.
    taylor_halvings : int
        Number of halvings of the Taylor step.
    slope_range : (float, float)
        Accepted range of the median Taylor slope. A correct gradient leaves a remainder
        of order 2 (or higher, when the second variation happens to vanish along ``d``);
        a wrong one leaves order 1.
    name : str
        Label used in the report.
    scale : float or array_like, optional
        Typical size of each coordinate (broadcast to the shape of ``x``); steps and
        random directions are proportional to it. Default: the RMS of ``x``. Give it
        per coordinate when ``x`` mixes units (e.g. mm translations and a quaternion).

    Returns
    -------
    GradientCheckReport
    """
    x0 = np.array(x, dtype=np.float64)
    shape = x0.shape
    flat = x0.ravel()

    def f(z: np.ndarray) -> float:
        return float(fun(z.reshape(shape))[0])

    value, grad = fun(x0.copy())
    value = float(value)
    grad = np.asarray(grad, dtype=np.float64)
    failures: list[str] = []
    if grad.shape != shape:
        raise ValueError(f"fun: gradient has shape {grad.shape}, expected the shape of x {shape}")
    if not np.isfinite(value) or not np.all(np.isfinite(grad)):
        failures.append("value or gradient is not finite")
    g = grad.ravel()
    if scale is None:
        S = np.full(flat.size, _scale_of(flat))
    else:
        S = np.broadcast_to(np.asarray(scale, dtype=np.float64), shape).ravel().copy()
        if not np.all(np.isfinite(S)) or np.any(S <= 0):
            raise ValueError("scale: expected finite positive values")
    h = rel_step  # steps are along directions already scaled by S
    rng = np.random.default_rng(seed)
    gnorm = float(np.linalg.norm(g * S))

    def richardson(d: np.ndarray) -> float:
        def cd(step):
            return (f(flat + step * d) - f(flat - step * d)) / (2 * step)

        return (4.0 * cd(h / 2) - cd(h)) / 3.0

    errs = []
    directions = []
    for _ in range(n_directions):
        z = rng.standard_normal(flat.size)
        d = S * z
        directions.append(d)
        fd = richardson(d)
        gd = float(g @ d)
        # A directional derivative far below the typical one (|g S||z|/sqrt(n)) is compared
        # against that typical size, so round-off in a near-zero derivative is not "100 %".
        typical = gnorm * np.linalg.norm(z) / np.sqrt(flat.size)
        denom = max(abs(gd), abs(fd), 1e-4 * typical, np.finfo(float).tiny)
        errs.append(abs(fd - gd) / denom)
    errs = np.array(errs)
    if not np.all(np.isfinite(errs)):
        failures.append("directional check produced non-finite values")
    elif np.any(errs > rtol):
        failures.append(f"directional relative error {np.max(errs):.2e} exceeds rtol {rtol:.1e}")

    coord_err = None
    if full is None:
        full = flat.size <= full_max_size
    if full:
        fd = np.empty(flat.size)
        for i in range(flat.size):
            e = np.zeros(flat.size)
            e[i] = S[i]
            fd[i] = richardson(e)
        gs = g * S  # derivative along each scaled coordinate
        ref = max(float(np.max(np.abs(gs))), float(np.max(np.abs(fd))), np.finfo(float).tiny)
        coord_err = float(np.max(np.abs(fd - gs)) / ref) if np.all(np.isfinite(fd - gs)) else np.inf
        if not coord_err <= rtol:
            worst = int(np.argmax(np.abs(np.nan_to_num(fd - gs, nan=np.inf))))
            failures.append(
                f"per-coordinate relative error {coord_err:.2e} exceeds rtol {rtol:.1e} "
                f"(worst at flat index {worst}: analytic {g[worst]:.6g}, numeric {fd[worst] / S[worst]:.6g})"
            )

    # Taylor test along the random direction with the largest directional derivative.
    if not directions:
        directions.append(S * rng.standard_normal(flat.size))
    d = max(directions, key=lambda v: abs(float(g @ v)))
    gd = float(g @ d)
    steps = taylor_rel_step * 0.5 ** np.arange(taylor_halvings + 1)
    rem = np.array([abs(f(flat + t * d) - value - t * gd) for t in steps])
    floor = 1e3 * _EPS * np.maximum(abs(value), np.abs(steps * gd)) + np.finfo(float).tiny
    above = rem > floor
    slopes = np.full(len(steps) - 1, np.nan)
    ok = above[:-1] & above[1:]
    slopes[ok] = np.log2(rem[:-1][ok] / rem[1:][ok])
    linear = not np.any(above)
    if not linear:
        valid = slopes[np.isfinite(slopes)]
        if valid.size == 0:
            failures.append("Taylor remainders are too close to round-off to estimate a slope")
        else:
            med = float(np.median(valid))
            if not (slope_range[0] <= med <= slope_range[1]):
                failures.append(
                    f"Taylor remainder slope {med:.2f} outside {slope_range} "
                    "(1 means the gradient is wrong)"
                )
    return GradientCheckReport(
        name=name,
        size=int(flat.size),
        scale=float(np.sqrt(np.mean(S * S))),
        step=float(h * np.sqrt(np.mean(S * S))),
        value=value,
        directional_rel_errors=errs,
        coordinate_max_rel_error=coord_err,
        taylor_steps=steps,
        taylor_remainders=rem,
        taylor_slopes=slopes,
        taylor_linear=bool(linear),
        rtol=rtol,
        slope_range=slope_range,
        failures=failures,
    )


def check_vjp(
    forward: Callable[[np.ndarray], np.ndarray],
    vjp: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x,
    *,
    seed: int = 0,
    **kwargs,
) -> GradientCheckReport:
    """Check a vector-Jacobian product through the scalar ``phi(x) = <w, forward(x)>``.

    ``w`` is a seeded random cotangent of the output's shape; the gradient of ``phi`` is
    ``vjp(x, w)``. Keyword arguments go to :func:`check_gradient`.
    """
    x0 = np.array(x, dtype=np.float64)
    y0 = np.asarray(forward(x0.copy()), dtype=np.float64)
    w = np.random.default_rng(seed + 7919).standard_normal(y0.shape)

    def phi(z):
        return float(np.sum(w * forward(z))), np.asarray(vjp(z, w), dtype=np.float64)

    return check_gradient(phi, x0, seed=seed, **kwargs)
