"""Occupancy of query points with respect to a closed mesh, with exact VJPs to the vertices.

Four models (paper section 2.1), each an object whose ``forward(V, F, P)`` returns the
occupancies ``o`` (N,) and their pull-back ``vjp`` (:class:`~meshrecon.dvs.occupancy_model.OccupancyVJP`):
``vjp(g)`` the gradient of ``<g, o>`` with respect to the ``(n, 3)`` vertices, ``vjp.to_points(g)``
the gradient with respect to the ``(N, 3)`` query points (what per-slice shifts need).
``forward`` validates its inputs and that the mesh is closed; ``trusted_forward`` is the same
without the checks, for loops whose inputs were validated once (a fit's template
precompute).

1. :class:`VertexQuadrature` (eq. 3): ``1/(4 pi) sum_v <n_v, E_q(v)> A*_v`` with
   area-weighted vertex normals and mixed-Voronoi (or barycentric) dual areas. The
   paper's default.
2. :class:`FaceQuadrature` (eq. 4): ``1/(4 pi) sum_f <n_f, E_q(c_f)> A_f``.
3. :class:`WindingNumber`: libigl's exact generalized winding number. For a closed mesh
   it is piecewise constant (0 outside, 1 inside): moving a vertex changes it only at
   points the surface sweeps over, so its gradient is zero almost everywhere. That is
   why the paper integrates the Gauss kernel by quadrature instead: the quadrature
   error makes the occupancy a smooth function of the vertices near the surface. Use
   it for evaluation and as an inside/outside sign.
4. :class:`SignedDistance`: ``sigmoid(-d / tau)`` of the signed distance ``d`` (negative
   inside; sign from the winding number, magnitude from libigl's AABB point-mesh
   distance), a band of width ``tau`` mm. Local and O(N log F).

``E_q(x) = (x - q) / |x - q|^3``, or with a ``core`` ``c`` (mm) the regularised
``(x - q) / (|x - q|^2 + c^2)^{3/2}`` (:mod:`meshrecon.dvs.dipoles`): the paper's kernel at
``core=0`` (the default). The quadratures are sharpened by :func:`sharpen` (eq. 5) inside
:class:`SoftOccupancy`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import igl
import numpy as np

from .._validate import as_choice, as_positive_float
from ..geometry.vertices import largest_displacement
from .closest import closest_points, scatter_barycentric, signed_closest_points
from .occupancy_model import OccupancyModel, pullback
from .quadratures import FaceQuadrature, VertexQuadrature, WindingNumber

__all__ = ["VertexQuadrature", "FaceQuadrature", "WindingNumber", "SignedDistance", "SoftOccupancy", "sharpen",
           "BETA_RANGE", "TAU_RANGE_MM", "PROFILES", "BAND_WIDTH"]

#: Accepted sharpening slopes; outside it a slope is rejected as absurd.
BETA_RANGE = (1e-2, 1e5)
#: Sharpening functions of :func:`sharpen`.
SHARPENINGS = ("tanh", "sigmoid", "none")
#: Accepted signed-distance bands in mm.
TAU_RANGE_MM = (1e-3, 1e3)


#: Profiles of :class:`SignedDistance`: the logistic ``sigmoid(-d / tau)``, or ``band``: a quintic
#: smootherstep that is exactly 0 or 1 beyond ``+-BAND_WIDTH * tau`` with the sigmoid's slope at 0.
PROFILES = ("sigmoid", "band")
#: Half-width of the ``band`` profile in units of ``tau``: the smootherstep's slope at its centre,
#: ``15 / (16 w)``, equals the sigmoid's ``1 / (4 tau)`` for ``w = 3.75 tau``.
BAND_WIDTH = 3.75
#: The narrow band's reference is renewed once the mesh and points have moved by more than this
#: fraction of the band's half-width (the queried band is ``w + delta`` wide: renewing early keeps it
#: near ``w``; a renewal queries every point once). Measured: 1, 0.5, 0.25, 0.125 of ``w`` took
#: 3.97, 3.56, 3.11, 3.26 s for the dense phantom's fit.
RENEW_FRACTION = 0.25


def _profile(d, tau: float, kind: str):
    """Occupancy ``o(d)`` and ``do/dd`` of signed distances ``d``."""
    if kind == "sigmoid":
        o = 0.5 * (1.0 + np.tanh(-d / (2.0 * tau)))  # sigmoid(-d / tau), overflow-free
        return o, -o * (1.0 - o) / tau
    w = BAND_WIDTH * tau
    u = np.clip((w - d) / (2.0 * w), 0.0, 1.0)  # 0 at d = w (outside), 1 at d = -w (inside)
    o = u * u * u * (u * (6.0 * u - 15.0) + 10.0)
    do_du = 30.0 * u * u * (u - 1.0) ** 2
    return o, -do_du / (2.0 * w)


@dataclass(frozen=True)
class SignedDistance(OccupancyModel):
    """A smooth occupancy of the signed distance ``d`` (mm): ``sigmoid(-d / tau)``, or a band.

    ``d = s |q - c(q)|`` with ``c(q)`` the closest point on the mesh (libigl AABB) and
    ``s = -1`` inside, ``+1`` outside: by the winding number (> 1/2 inside; any mesh) or,
    with ``sign="pseudonormal"``, by the pseudonormal at the closest feature, found in the
    same tree search (a closed manifold mesh, such as a template and its fits; about a
    third less time).

    ``profile="band"``: the quintic smootherstep of ``d`` over ``[-w, w]``, ``w =
    BAND_WIDTH tau`` (twice continuously differentiable, the sigmoid's slope at ``d = 0``),
    exactly 1 inside and 0 outside the band. Points outside the band then need no distance
    at all, and the model keeps a *narrow band* between calls: it remembers every point's
    signed distance ``d0`` at a reference mesh ``V0`` (and points ``P0``); while the mesh and
    the points have moved by at most ``delta`` (the largest vertex plus the largest point
    displacement), ``|d| >= |d0| - delta``, so a point with ``|d0| >= w + delta`` is still
    saturated, on the same side, and is not queried. The result is exactly what a fresh
    evaluation gives; the reference is renewed (every point queried) once ``delta`` exceeds
    ``RENEW_FRACTION * w``, or when the point set changes.

    Notes
    -----
    The closest point ``c = sum_i b_i x_i`` (barycentric ``b`` on the closest face) is a
    minimiser, so by the envelope theorem ``d|q - c| / d x_i = -b_i u`` with
    ``u = (q - c) / |q - c|``, whichever feature (face, edge, vertex) is closest; hence
    ``dd/dx_i = -b_i s u`` and, for the query point, ``dd/dq = s u``; ``do/dd`` is the
    profile's slope.
    """

    tau: float = 1.0
    sign: str = "winding"
    profile: str = "sigmoid"
    _band: dict = field(default_factory=dict, compare=False, repr=False)
    name = "sdf"

    def __post_init__(self):
        as_choice(self.sign, "sign", ("winding", "pseudonormal"))
        as_choice(self.profile, "profile", PROFILES)
        tau = as_positive_float(self.tau, "tau")
        if not (TAU_RANGE_MM[0] <= tau <= TAU_RANGE_MM[1]):
            raise ValueError(f"tau: a band of {tau} mm is absurd; expected {TAU_RANGE_MM[0]}..{TAU_RANGE_MM[1]} mm")

    def _signed(self, V, F, P):
        if self.sign == "pseudonormal":
            cp, inside = signed_closest_points(P, V, F)
        else:
            cp = closest_points(P, V, F)
            inside = np.asarray(igl.fast_winding_number(V, F, P)) > 0.5
        return cp, np.where(inside, -1.0, 1.0)

    def _queried(self, V, P):
        """Indices of the points to query (None: all, and the reference is renewed)."""
        if self.profile != "band":
            return None
        ref = self._band
        if not ref or ref["V"].shape != V.shape or ref["P"].shape != P.shape:
            return None
        delta = largest_displacement(V, ref["V"]) + largest_displacement(P, ref["P"])
        w = BAND_WIDTH * self.tau
        if delta > RENEW_FRACTION * w:
            return None
        return np.flatnonzero(np.abs(ref["d"]) < w + delta)

    def trusted_forward(self, V, F, P):
        N, n = P.shape[0], V.shape[0]
        idx = self._queried(V, P)
        if idx is not None and idx.size == 0:  # every point saturated
            o = (self._band["d"] < 0).astype(np.float64)
            return o, pullback(lambda g: np.zeros((n, 3)), lambda g: np.zeros((N, 3)), N)
        cp, s = self._signed(V, F, P if idx is None else P[idx])
        d = s * cp.distance
        if idx is None:
            if self.profile == "band":
                self._band.update(V=V.copy(), P=P.copy(), d=d.copy())
            o, do_dd = _profile(d, self.tau, self.profile)
        else:
            o = (self._band["d"] < 0).astype(np.float64)  # saturated: 1 inside, 0 outside
            o[idx], do_dd = _profile(d, self.tau, self.profile)
        Pq = P if idx is None else P[idx]
        u = cp.directions(Pq)

        def _g(g):
            return g if idx is None else g[idx]

        def dV(g):
            gd = _g(g) * do_dd
            return scatter_barycentric(cp, (-gd * s)[:, None] * u, n)  # dd/dx_i = -b_i s u

        def dP(g):
            gd = (_g(g) * do_dd * s)[:, None] * u  # dd/dq = s u
            if idx is None:
                return gd
            out = np.zeros((N, 3))
            out[idx] = gd
            return out

        return o, pullback(dV, dP, N)


def sharpen(o, beta: float, kind: str = "tanh"):
    """Sharpen a quadrature occupancy towards 0/1 (paper eq. 5).

    ``kind="tanh"``: ``(1 + tanh(beta (o - 1/2))) / 2``; ``kind="sigmoid"``:
    ``1 / (1 + exp(-beta (o - 1/2)))`` (the tanh form with slope ``beta / 2``);
    ``kind="none"``: ``o`` unchanged. Eq. 5 as printed, ``tanh(beta o - 1/2)``, maps to
    (-1, 1); we use the form that maps the decision level 1/2 to 1/2 and stays in (0, 1).

    Returns
    -------
    s : (N,) ndarray
    ds_do : (N,) ndarray
    """
    o = np.asarray(o, dtype=np.float64)
    as_choice(kind, "kind", SHARPENINGS)
    if kind == "none":
        return o.copy(), np.ones_like(o)
    beta = as_positive_float(beta, "beta")
    if not (BETA_RANGE[0] <= beta <= BETA_RANGE[1]):
        raise ValueError(f"beta: slope {beta} is absurd; expected {BETA_RANGE[0]}..{BETA_RANGE[1]}")
    if kind == "tanh":
        t = np.tanh(beta * (o - 0.5))
        return 0.5 * (1.0 + t), 0.5 * beta * (1.0 - t * t)
    t = np.tanh(0.5 * beta * (o - 0.5))  # "sigmoid"
    s = 0.5 * (1.0 + t)
    return s, beta * s * (1.0 - s)


@dataclass(frozen=True)
class SoftOccupancy:
    """A model followed by sharpening: ``s(o(V))`` with its VJP.

    Parameters
    ----------
    model : VertexQuadrature, FaceQuadrature, WindingNumber or SignedDistance
    beta : float
        Sharpening slope (ignored when ``kind="none"``).
    kind : {"tanh", "sigmoid", "none"}
    """

    model: object
    beta: float = 10.0
    kind: str = "tanh"

    def __post_init__(self):
        sharpen(np.zeros(1), self.beta, self.kind)  # validates beta and kind

    @property
    def name(self) -> str:
        return f"{self.model.name}+{self.kind}"

    def forward(self, V, F, P):
        return self._sharpened(*self.model.forward(V, F, P))

    def trusted_forward(self, V, F, P):
        return self._sharpened(*self.model.trusted_forward(V, F, P))

    def _sharpened(self, o, vjp_o):
        s, ds = sharpen(o, self.beta, self.kind)
        return s, pullback(lambda g: vjp_o(g * ds), lambda g: vjp_o.to_points(g * ds), s.shape[0])
