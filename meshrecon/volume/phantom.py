"""An analytic volumetric phantom: a truncated ellipsoidal shell, where the Laplace fields are known.

The endocardium and the epicardium are *confocal* prolate spheroids (semi-axes ``a`` across,
``c`` along z, the same focal distance ``d = sqrt(c^2 - a^2)``), cut by their equatorial plane
``z = 0`` (the base), the apex at ``z = -c_epi``. In prolate spheroidal coordinates
``cosh xi = (r1 + r2) / (2 d)`` (``r1``, ``r2`` the distances to the foci ``(0, 0, +-d)``) each
wall is a level set of ``xi``, and a function of ``xi`` alone is harmonic when
``sinh(xi) u'(xi)`` is constant: ``u = log tanh(xi / 2)``. So the transmural Laplace problem (0 on
the endocardium, 1 on the epicardium, zero flux through the base) has the exact solution

    phi = (log tanh(xi/2) - log tanh(xi_endo/2)) / (log tanh(xi_epi/2) - log tanh(xi_endo/2)),

which has no flux through ``z = 0`` because ``grad xi`` is horizontal there (symmetry). The
rule's local frame is known too: ``e_t`` along ``grad xi`` (the bisector of the two focal
directions), ``e_l`` the meridian direction towards the base (by axial symmetry the apicobasal
field's gradient, less its transmural part, lies in the meridian plane), so the helix angle of
the fibres is known at every point. The canonical frame is the world frame.
"""

from __future__ import annotations

import numpy as np

from .tetmesh import FACET_TAGS, gmsh_tag_index

__all__ = ["ShellPhantom", "SHELL"]


class ShellPhantom:
    """Confocal prolate-spheroidal shell: endocardial semi-axes ``a_endo`` x ``c_endo``, epicardial ``a_epi``.

    The default (22 x 45 mm inside, 30 mm epicardial radius) has a lateral wall of 8 mm and an
    apical one of 4.4 mm, like a left ventricle, and an enclosed cavity of 46 ml.
    """

    def __init__(self, a_endo: float = 22.0, c_endo: float = 45.0, a_epi: float = 30.0):
        if not 0 < a_endo < c_endo or a_epi <= a_endo:
            raise ValueError(f"shell: expected 0 < a_endo < c_endo and a_epi > a_endo, got {a_endo}, {c_endo}, {a_epi}")
        self.a_endo, self.c_endo, self.a_epi = float(a_endo), float(c_endo), float(a_epi)
        self.focus = float(np.sqrt(c_endo**2 - a_endo**2))
        self.c_epi = float(np.sqrt(a_epi**2 + self.focus**2))

    def xi(self, X) -> np.ndarray:
        """The prolate spheroidal radial coordinate of points ``X``."""
        X = np.asarray(X, float)
        r1 = np.linalg.norm(X - [0.0, 0.0, self.focus], axis=1)
        r2 = np.linalg.norm(X + [0.0, 0.0, self.focus], axis=1)
        return np.arccosh(np.maximum((r1 + r2) / (2.0 * self.focus), 1.0))

    def transmural(self, X) -> np.ndarray:
        """The exact transmural coordinate of points ``X`` of the shell."""
        g = lambda xi: np.log(np.tanh(0.5 * xi))  # noqa: E731
        lo, hi = g(np.arccosh(self.c_endo / self.focus)), g(np.arccosh(self.c_epi / self.focus))
        return (g(self.xi(X)) - lo) / (hi - lo)

    def local_frames(self, X):
        """The exact ``(e_c, e_l, e_t)`` of the rule at points ``X`` (off the axis)."""
        X = np.asarray(X, float)
        u1 = X - [0.0, 0.0, self.focus]
        u2 = X + [0.0, 0.0, self.focus]
        e_t = u1 / np.linalg.norm(u1, axis=1, keepdims=True) + u2 / np.linalg.norm(u2, axis=1, keepdims=True)
        e_t /= np.linalg.norm(e_t, axis=1, keepdims=True)
        e_l = np.array([0.0, 0.0, 1.0]) - e_t[:, 2:] * e_t
        e_l /= np.linalg.norm(e_l, axis=1, keepdims=True)
        return np.cross(e_l, e_t), e_l, e_t

    def surface(self, edge_mm: float = 1.5):
        """``(V, F, facet_tags)``: the shell's boundary triangulated by gmsh's OCC kernel, outward faces."""
        import gmsh

        gmsh.initialize(["-noenv"], readConfigFiles=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.model.add("shell")
            occ = gmsh.model.occ
            big, small = occ.addSphere(0, 0, 0, 1.0), occ.addSphere(0, 0, 0, 1.0)
            occ.dilate([(3, big)], 0, 0, 0, self.a_epi, self.a_epi, self.c_epi)
            occ.dilate([(3, small)], 0, 0, 0, self.a_endo, self.a_endo, self.c_endo)
            shell, _ = occ.cut([(3, big)], [(3, small)])
            L = 4.0 * self.c_epi
            box = occ.addBox(-L, -L, -L, 2 * L, 2 * L, L)
            occ.intersect(shell, [(3, box)])
            occ.synchronize()
            gmsh.option.setNumber("Mesh.MeshSizeMax", edge_mm)
            gmsh.option.setNumber("Mesh.MeshSizeMin", 0.5 * edge_mm)
            gmsh.model.mesh.generate(2)
            tags, coords, _ = gmsh.model.mesh.getNodes()
            tris = []
            for dim, tag in gmsh.model.getEntities(2):
                et, _, conn = gmsh.model.mesh.getElements(dim, tag)
                tris.append(np.asarray(conn[list(et).index(2)], np.int64).reshape(-1, 3))
        finally:
            gmsh.finalize()
        index = gmsh_tag_index(tags)
        X = np.asarray(coords, float).reshape(-1, 3)
        F = index[np.concatenate(tris)]
        used = np.unique(F)
        remap = np.full(X.shape[0], -1, np.int64)
        remap[used] = np.arange(used.size)
        V, F = X[used], remap[F]
        c = V[F].mean(axis=1)
        level = np.hypot(c[:, 0], c[:, 1]) ** 2 / self.a_endo**2 + c[:, 2] ** 2 / self.c_endo**2
        ftags = np.where(np.abs(c[:, 2]) < 1e-6 * self.c_epi, FACET_TAGS["base"],
                         np.where(level < 1.05, FACET_TAGS["endocardium"], FACET_TAGS["epicardium"]))
        # outward: away from the shell's interior (the endocardium's faces point into the cavity)
        n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        radial = c * [1.0 / self.a_endo**2, 1.0 / self.a_endo**2, 1.0 / self.c_endo**2]
        out = np.where(ftags[:, None] == FACET_TAGS["base"], [[0.0, 0.0, 1.0]],
                       np.where(ftags[:, None] == FACET_TAGS["endocardium"], -radial, radial))
        flip = np.sum(n * out, axis=1) < 0
        F[flip] = F[flip][:, [0, 2, 1]]
        return V, F, ftags


#: The default phantom.
SHELL = ShellPhantom()
