"""OBJ, OFF and STL readers and writers.

OBJ and OFF store indexed vertices: order is kept exactly, nothing is merged or dropped,
and coordinates are written with 17 significant digits so a round trip is exact.

STL stores a soup of triangles with float32 corners and no vertex indices. Reading it
necessarily merges corners with identical coordinates (in order of first appearance);
writing it loses the vertex order and rounds to float32. Use PLY or OBJ when vertex
correspondence matters.
"""

from __future__ import annotations

import numpy as np

__all__ = ["read_obj", "write_obj", "read_off", "write_off", "read_stl", "write_stl"]


def _floats(tok, path, ln):
    try:
        return [float(t) for t in tok]
    except ValueError as exc:
        raise ValueError(f"{path}: line {ln}: expected numbers, got {' '.join(tok)!r}") from exc


def read_obj(path: str):
    """Read vertices and triangles of a Wavefront OBJ file."""
    V, F = [], []
    with open(path, "r", encoding="utf-8", errors="replace") as fh:
        for ln, line in enumerate(fh, start=1):
            tok = line.split()
            if not tok:
                continue
            if tok[0] == "v":
                if len(tok) < 4:
                    raise ValueError(f"{path}: line {ln}: vertex needs 3 coordinates, got {len(tok) - 1}")
                V.append(_floats(tok[1:4], path, ln))
            elif tok[0] == "f":
                if len(tok) != 4:
                    raise ValueError(f"{path}: line {ln}: face has {len(tok) - 1} vertices; only triangles are supported")
                idx = []
                for t in tok[1:]:
                    try:
                        k = int(t.split("/")[0])
                    except ValueError as exc:
                        raise ValueError(f"{path}: line {ln}: bad face index {t!r}") from exc
                    if k == 0:
                        raise ValueError(f"{path}: line {ln}: OBJ indices start at 1, found 0")
                    idx.append(k - 1 if k > 0 else len(V) + k)
                F.append(idx)
    return np.array(V, dtype=np.float64).reshape(-1, 3), np.array(F, dtype=np.int64).reshape(-1, 3), {}


def write_obj(path: str, V, F) -> None:
    with open(path, "w", encoding="ascii") as fh:
        fh.write("# written by meshrecon (units: mm)\n")
        np.savetxt(fh, V, fmt="v %.17g %.17g %.17g")
        np.savetxt(fh, F + 1, fmt="f %d %d %d")


def read_off(path: str):
    """Read an OFF file (triangles only; comments with '#')."""
    with open(path, "r", encoding="utf-8", errors="replace") as fh:
        lines = [(i, ln.split("#")[0].split()) for i, ln in enumerate(fh, start=1)]
    lines = [(i, t) for i, t in lines if t]
    if not lines or not lines[0][1][0].endswith("OFF"):
        raise ValueError(f"{path}: not an OFF file (first token is not 'OFF')")
    head = lines[0][1][1:]
    rest = lines[1:]
    if not head:
        if not rest:
            raise ValueError(f"{path}: truncated OFF file: no counts line")
        head, rest = rest[0][1], rest[1:]
    try:
        nv, nf = int(head[0]), int(head[1])
    except (ValueError, IndexError) as exc:
        raise ValueError(f"{path}: malformed OFF counts line {' '.join(head)!r}") from exc
    if len(rest) < nv + nf:
        raise ValueError(f"{path}: truncated: {nv} vertices and {nf} faces declared, {len(rest)} data lines present")
    V = np.array([_floats(t[:3], path, i) for i, t in rest[:nv]], dtype=np.float64).reshape(-1, 3)
    F = []
    for i, t in rest[nv : nv + nf]:
        if t[0] != "3" or len(t) < 4:
            raise ValueError(f"{path}: line {i}: face has {t[0]} vertices; only triangles are supported")
        try:
            F.append([int(x) for x in t[1:4]])
        except ValueError as exc:
            raise ValueError(f"{path}: line {i}: bad face index in {' '.join(t)!r}") from exc
    return V, np.array(F, dtype=np.int64).reshape(-1, 3), {}


def write_off(path: str, V, F) -> None:
    with open(path, "w", encoding="ascii") as fh:
        fh.write(f"OFF\n# written by meshrecon (units: mm)\n{V.shape[0]} {F.shape[0]} 0\n")
        np.savetxt(fh, V, fmt="%.17g %.17g %.17g")
        np.savetxt(fh, F, fmt="3 %d %d %d")


_STL_DT = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def read_stl(path: str):
    """Read binary or ASCII STL, merging bit-identical corners in order of appearance."""
    with open(path, "rb") as fh:
        data = fh.read()
    corners = None
    if len(data) >= 84:
        n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if len(data) == 84 + 50 * n:
            corners = np.frombuffer(data, dtype=_STL_DT, count=n, offset=84)["v"].reshape(-1, 3)
    if corners is None:
        if not data.lstrip().startswith(b"solid"):
            raise ValueError(f"{path}: not an STL file (binary size mismatch and no 'solid' keyword)")
        pts = []
        for ln, line in enumerate(data.decode("ascii", errors="replace").splitlines(), start=1):
            tok = line.split()
            if tok and tok[0] == "vertex":
                pts.append(_floats(tok[1:4], path, ln))
        if not pts or len(pts) % 3:
            raise ValueError(f"{path}: ASCII STL has {len(pts)} vertices, not a positive multiple of 3")
        corners = np.array(pts, dtype=np.float32)
    corners = np.asarray(corners, dtype=np.float32)
    uniq, first, inv = np.unique(corners, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)  # renumber by first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    V = uniq[order].astype(np.float64)
    F = rank[inv.ravel()].reshape(-1, 3).astype(np.int64)
    return V, F, {}


def write_stl(path: str, V, F) -> None:
    X = V[F]
    nrm = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.divide(nrm, ln, out=np.zeros_like(nrm), where=ln > 0)
    rec = np.zeros(F.shape[0], dtype=_STL_DT)
    rec["n"], rec["v"] = nrm, X
    with open(path, "wb") as fh:
        fh.write(b"meshrecon binary STL (units: mm)".ljust(80, b" "))
        fh.write(np.uint32(F.shape[0]).tobytes())
        fh.write(rec.tobytes())
