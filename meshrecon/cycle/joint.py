"""The joint refinement of a cycle: every frame's GHD coefficients at once, coupled in time.

After the frame-by-frame fits (each warm-started from its neighbour), one L-BFGS run refines
all frames together on

    f(x) = sum_t f_t(x_t) + S(V_1..V_T) + I(V_1..V_T),

with ``f_t`` frame ``t``'s own objective at the finest band (data term, thickness, shape
prior; its blocks: the modes, and the slice shifts when they are estimated), ``x`` the frames'
parameter vectors one after the other, and two coupling terms on the frames' vertices:

* :class:`TemporalSmoothnessTerm` ``S = w (T / 25)^3 / n sum_t sum_i |V_{t+1,i} - 2 V_{t,i} + V_{t-1,i}|^2``
  (mm^2; second differences of every vertex's trajectory, wrapped around when the frames
  cover a whole cycle, ``periodic``). With ``T`` frames a cycle the second differences of a
  given motion scale as ``1 / T^2``, so the factor ``T^3`` makes ``S`` a discretised
  ``integral |acceleration|^2 dt``: the same motion costs the same whatever the frame count
  (``w`` is the weight per frame pair at 25 frames);
* :class:`CycleIncompressibilityTerm` ``I = w sum_t (vol_t / mean(vol) - 1)^2`` of the
  myocardial (wall) volumes: every frame's held to the mean over the cycle (the paper's
  weak incompressibility, eq. 9, without a privileged reference frame); or, as real
  constraints for MMA, :class:`CycleVolumeBand`: every frame's within ``+-band`` of the mean.

Each term reads every frame's vertices (``"Vs"``) and returns its value and their cotangent, one per
frame, in the terms' dialect (``value, {"Vs": cotangents}``); :class:`CycleObjective` adds
them to the frames' own cotangents and pulls each back through its frame's blocks (the chain
rule of :class:`meshrecon.fitting.objective.Objective`, once per frame).

``S`` is a sum of squares of a fixed linear map ``D`` of the stacked vertices (the second
difference along the frames): ``dS/dV = 2 w / n D^T D V``. For ``I`` with
``r_k = vol_k / m - 1`` and ``m = mean(vol)``:
``dI/dvol_t = 2 w (r_t / m - sum_k r_k vol_k / (T m^2))``, then ``dvol_t/dV_t`` is the
enclosed-volume gradient.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import enclosed_volume, enclosed_volume_vjp

__all__ = ["TemporalSmoothnessTerm", "CycleIncompressibilityTerm", "CycleVolumeBand", "CycleObjective",
           "second_difference", "REFERENCE_FRAMES"]

#: Frame count at which the smoothness weight is the plain weight per frame pair.
REFERENCE_FRAMES = 25


def second_difference(Vs: np.ndarray, periodic: bool) -> np.ndarray:
    """``V_{t+1} - 2 V_t + V_{t-1}`` for every frame ``t`` that has both neighbours (all, when ``periodic``).

    Parameters
    ----------
    Vs : (T, n, 3) float ndarray

    Returns
    -------
    (T, n, 3) if periodic else (T - 2, n, 3)
    """
    if periodic:
        return np.roll(Vs, -1, axis=0) - 2.0 * Vs + np.roll(Vs, 1, axis=0)
    return Vs[2:] - 2.0 * Vs[1:-1] + Vs[:-2]


def _second_difference_vjp(G: np.ndarray, T: int, periodic: bool) -> np.ndarray:
    """The adjoint of :func:`second_difference`: ``(T, n, 3)`` from a cotangent of its output."""
    if periodic:
        return np.roll(G, 1, axis=0) - 2.0 * G + np.roll(G, -1, axis=0)
    out = np.zeros((T,) + G.shape[1:])
    out[2:] += G
    out[1:-1] -= 2.0 * G
    out[:-2] += G
    return out


@dataclass(frozen=True)
class TemporalSmoothnessTerm:
    """``weight (T / 25)^3 / n * sum |second differences of the vertex trajectories|^2`` (see the module notes)."""

    weight: float
    periodic: bool = False
    reads = ("Vs",)

    def __call__(self, state):
        Vs = np.asarray(state["Vs"], float)
        T, n = Vs.shape[0], Vs.shape[1]
        if T < 3:
            return 0.0, {"Vs": np.zeros_like(Vs)}
        D = second_difference(Vs, self.periodic)
        c = self.weight * (T / REFERENCE_FRAMES) ** 3 / n
        return float(c * np.sum(D * D)), {"Vs": _second_difference_vjp(2.0 * c * D, T, self.periodic)}


@dataclass(frozen=True)
class CycleIncompressibilityTerm:
    """``weight * sum_t (vol_t / mean(vol) - 1)^2`` of the frames' enclosed (wall) volumes."""

    F: np.ndarray
    weight: float
    reads = ("Vs",)

    def __call__(self, state):
        Vs = state["Vs"]
        vols = np.array([enclosed_volume(V, self.F) for V in Vs])
        T, m = vols.size, float(np.mean(vols))
        r = vols / m - 1.0
        dvol = 2.0 * self.weight * (r / m - float(np.sum(r * vols)) / (T * m * m))
        return float(self.weight * np.sum(r * r)), {"Vs": np.stack([enclosed_volume_vjp(V, self.F, d)
                                                                    for V, d in zip(Vs, dvol)])}


class CycleObjective:
    """``f(x), df/dx`` of the frames' objectives plus coupling terms on their vertices.

    Parameters
    ----------
    objectives : list of Objective
        One per frame, in time order (:class:`meshrecon.fitting.objective.Objective`).
    couplings : list
        Terms in the house dialect, reading every frame's vertices ``"Vs"`` ``(T, n, 3)``:
        ``term({"Vs": Vs}) -> (value, {"Vs": (T, n, 3) cotangents})``.
    shared : sequence of str
        Blocks (by name, e.g. ``"shifts"``) that the frames share: one copy in ``x``, seen by
        every frame, its gradient the sum of the frames'. Slice shifts are shared slice by
        slice: ``x`` holds the shifts of every slice that any frame shifts, and each frame reads
        those of its own shifted slices (a slice without myocardium at end-systole is a
        reference in that frame only). Shared only where the layouts agree: the same shifted
        slices in every frame, or no gauge projection (long-axis references present); other
        blocks need one size. :attr:`shared` lists those that are.

    Notes
    -----
    ``x`` is every frame's own parameters in time order, then each shared block once. With
    ``x_t = (own_t, S_t shared)`` (``S_t`` selects frame ``t``'s entries),
    ``df/d own_t = (df_t/dx_t)[own]`` and ``df/d shared = sum_t S_t^T (df_t/dx_t)[shared]``.
    """

    def __init__(self, objectives, couplings, shared=()):
        self.objectives = list(objectives)
        self.couplings = list(couplings)
        maps = {name: _share_map(self.objectives, name) for name in shared}
        self.shared = [name for name in shared if maps[name] is not None]
        self._own, self._frame, k = [], [], 0
        for obj in self.objectives:
            own = np.ones(obj.size, bool)
            for name in self.shared:
                if name in obj.slices:
                    own[obj.slices[name]] = False
            self._own.append(np.flatnonzero(own))
            self._frame.append(slice(k, k + self._own[-1].size))
            k += self._own[-1].size
        self._shared, self._maps = {}, {}
        for name in self.shared:
            size, self._maps[name] = maps[name]
            self._shared[name] = slice(k, k + size)
            k += size
        self.size = k

    def scatter(self, k, gt, g) -> None:
        """Add frame ``k``'s gradient ``gt`` (over its ``x_k``) into ``g`` (over ``x``)."""
        obj = self.objectives[k]
        g[self._frame[k]] += gt[self._own[k]]
        for name, gsl in self._shared.items():
            if name in obj.slices:
                np.add.at(g[gsl], self._maps[name][k], gt[obj.slices[name]])

    def x0(self) -> np.ndarray:
        x = np.empty(self.size)
        for obj, own, sl in zip(self.objectives, self._own, self._frame):
            x[sl] = obj.x0()[own]
        for name, sl in self._shared.items():  # the frames' mean as the common start
            total, count = np.zeros(sl.stop - sl.start), np.zeros(sl.stop - sl.start)
            for obj, pos in zip(self.objectives, self._maps[name]):
                if name in obj.slices:
                    np.add.at(total, pos, obj.x0()[obj.slices[name]])
                    np.add.at(count, pos, 1.0)
            x[sl] = total / np.maximum(count, 1.0)
        return x

    def parts(self, x):
        """Every frame's full parameter vector ``x_t`` at ``x``."""
        out = []
        for obj, own, sl in zip(self.objectives, self._own, self._frame):
            xt = np.empty(obj.size)
            xt[own] = x[sl]
            for name, gsl in self._shared.items():
                if name in obj.slices:
                    xt[obj.slices[name]] = x[gsl][self._maps[name][len(out)]]
            out.append(xt)
        return out

    def coupling_values(self, x) -> dict:
        """Each coupling term's value at ``x`` (for the report)."""
        Vs = np.stack([obj.state(p)["V"] for obj, p in zip(self.objectives, self.parts(x))])
        return {type(c).__name__: float(c({"Vs": Vs})[0]) for c in self.couplings}

    def __call__(self, x):
        parts = self.parts(x)
        evals = [obj.evaluate(p) for obj, p in zip(self.objectives, parts)]
        value = float(sum(e[0] for e in evals))
        Vs = np.stack([e[1]["V"] for e in evals])
        extra = np.zeros_like(Vs)
        for term in self.couplings:
            v, cot = term({"Vs": Vs})
            dVs = cot["Vs"]
            value += v
            extra += dVs
        g = np.zeros(self.size)
        for k, (obj, p, (_, s, cot)) in enumerate(zip(self.objectives, parts, evals)):
            cot = dict(cot)
            cot["V"] = cot["V"] + extra[k] if "V" in cot else extra[k]
            self.scatter(k, obj.gradient(p, s, cot), g)
        return value, g

    def update(self, x) -> None:
        """Store every frame's blocks at ``x``."""
        for obj, p in zip(self.objectives, self.parts(x)):
            obj.update(p)


def _share_map(objectives, name):
    """``(size, positions)`` of a block shared by the frames: ``positions[k]`` maps frame ``k``'s
    entries of block ``name`` into the shared vector; None when the layouts cannot be shared."""
    blocks = [next((b for b in obj.blocks if b.name == name and b.free and name in obj.slices), None)
              for obj in objectives]
    present = [b for b in blocks if b is not None]
    if len(present) < 2:
        return None
    if not all(hasattr(b, "index") for b in present):  # a block without slices: one layout, one size
        if len(present) < len(blocks) or any(b.size != present[0].size for b in present):
            return None
        return present[0].size, [np.arange(b.size) for b in blocks]
    same = all(np.array_equal(b.index, present[0].index) and np.allclose(b.C, present[0].C) for b in present)
    if not same and not all(np.allclose(b.C, np.eye(b.C.shape[0])) for b in present):
        return None  # gauge projections over different slice sets: the same x would mean different shifts
    union = np.unique(np.concatenate([b.index for b in present]))
    positions = []
    for b in blocks:
        if b is None:
            positions.append(np.zeros(0, np.int64))
            continue
        p = np.searchsorted(union, b.index)
        positions.append(np.stack([2 * p, 2 * p + 1], axis=1).ravel())
    return 2 * union.size, positions


class CycleVolumeBand:
    """MMA constraints ``|vol_t / mean(vol) - 1| <= band`` for every frame ``t`` of a :class:`CycleObjective`.

    The hard form of :class:`CycleIncompressibilityTerm`: ``2 T`` inequalities ``c(x) <= 0``,
    ``c_t^+ = vol_t / m - 1 - band`` and ``c_t^- = 1 - vol_t / m - band`` with ``m`` the mean.
    ``d(vol_t / m)/d vol_k = delta_tk / m - vol_t / (T m^2)``; each frame's ``d vol_k / dx_k`` is
    computed once per ``x`` (by its frame's pull-back) and every constraint combines them.
    """

    def __init__(self, joint: CycleObjective, F: np.ndarray, band: float):
        self.joint, self.F, self.band = joint, np.asarray(F), float(band)
        self._key, self._cache = None, None

    def _at(self, x):
        key = x.tobytes()
        if key != self._key:
            vols, grads = [], []
            for k, (obj, p) in enumerate(zip(self.joint.objectives, self.joint.parts(x))):
                s = obj.state(p)
                vols.append(enclosed_volume(s["V"], self.F))
                g = np.zeros(self.joint.size)
                self.joint.scatter(k, obj.gradient(p, s, {"V": enclosed_volume_vjp(s["V"], self.F)}), g)
                grads.append(g)
            self._key, self._cache = key, (np.array(vols), np.stack(grads))
        return self._cache

    def ratio(self, x, t):
        """``vol_t / mean(vol)`` and its gradient."""
        vols, grads = self._at(x)
        T, m = vols.size, float(vols.mean())
        coef = -vols[t] / (T * m * m) * np.ones(T)
        coef[t] += 1.0 / m
        return float(vols[t] / m), coef @ grads

    def constraints(self) -> list:
        """The ``2 T`` constraints, for :func:`meshrecon.fitting.optimize.minimize` with ``method="mma"``."""
        from ..fitting.optimize import Constraint

        out = []
        for t in range(len(self.joint.objectives)):
            def upper(x, t=t):
                r, g = self.ratio(np.asarray(x, float), t)
                return r - 1.0 - self.band, g

            def lower(x, t=t):
                r, g = self.ratio(np.asarray(x, float), t)
                return 1.0 - r - self.band, -g

            out += [Constraint(upper, f"volume_frame{t}_high", tol=1e-6),
                    Constraint(lower, f"volume_frame{t}_low", tol=1e-6)]
        return out
