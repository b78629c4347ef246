"""PLY reader and writer (ASCII and binary), keeping vertex order and vertex properties."""

from __future__ import annotations

import numpy as np

__all__ = ["read_ply", "write_ply"]

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


class _Element:
    def __init__(self, name, count):
        self.name, self.count = name, count
        self.props = []  # (name, dtype) or (name, ("list", count_dtype, item_dtype))


def _parse_header(data: bytes, path: str):
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ValueError(f"{path}: not a PLY file (no 'ply' magic or no 'end_header')")
    nl = data.find(b"\n", end)
    body_start = nl + 1 if nl >= 0 else len(data)
    lines = data[:end].decode("ascii", errors="replace").splitlines()
    fmt, elements = None, []
    for ln, line in enumerate(lines[1:], start=2):
        tok = line.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        if tok[0] == "format":
            fmt = tok[1] if len(tok) > 1 else None
        elif tok[0] == "element":
            if len(tok) != 3 or not tok[2].isdigit():
                raise ValueError(f"{path}: line {ln}: malformed element line {line!r}")
            elements.append(_Element(tok[1], int(tok[2])))
        elif tok[0] == "property":
            if not elements:
                raise ValueError(f"{path}: line {ln}: property before any element")
            if tok[1] == "list":
                if len(tok) != 5 or tok[2] not in _TYPES or tok[3] not in _TYPES:
                    raise ValueError(f"{path}: line {ln}: unsupported list property {line!r}")
                elements[-1].props.append((tok[4], ("list", _TYPES[tok[2]], _TYPES[tok[3]])))
            else:
                if len(tok) != 3 or tok[1] not in _TYPES:
                    raise ValueError(f"{path}: line {ln}: unsupported property type in {line!r}")
                elements[-1].props.append((tok[2], _TYPES[tok[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ValueError(f"{path}: unsupported PLY format {fmt!r}")
    return fmt, elements, body_start


def _read_binary(buf: memoryview, offset: int, el: _Element, endian: str, path: str):
    """Read one element; returns (dict of arrays, new offset)."""
    lists = [p for p in el.props if isinstance(p[1], tuple)]
    scalar_dt = [(n, endian + t) for n, t in el.props if not isinstance(t, tuple)]
    if not lists:
        dt = np.dtype(scalar_dt)
        need = dt.itemsize * el.count
        if len(buf) - offset < need:
            raise ValueError(
                f"{path}: truncated: element '{el.name}' needs {need} bytes, {len(buf) - offset} remain"
            )
        arr = np.frombuffer(buf, dtype=dt, count=el.count, offset=offset)
        return {n: arr[n] for n, _ in scalar_dt}, offset + need
    if el.name != "face" or len(lists) != 1:
        raise ValueError(f"{path}: list properties are supported on the face element only")
    # Assume triangles; verify every count is 3.
    fields = []
    for n, t in el.props:
        if isinstance(t, tuple):
            fields += [(n + "__count", endian + t[1]), (n, endian + t[2], (3,))]
        else:
            fields.append((n, endian + t))
    dt = np.dtype(fields)
    lname = lists[0][0]
    avail = (len(buf) - offset) // dt.itemsize
    arr = np.frombuffer(buf, dtype=dt, count=min(avail, el.count), offset=offset)
    counts = arr[lname + "__count"]
    bad = np.flatnonzero(counts != 3)
    if bad.size:
        raise ValueError(f"{path}: face {int(bad[0])} has {int(counts[bad[0]])} vertices; only triangles are supported")
    if avail < el.count:
        raise ValueError(f"{path}: truncated: {el.count} faces declared, {avail} present")
    out = {n: arr[n] for n, *_ in fields if not n.endswith("__count")}
    return out, offset + dt.itemsize * el.count


def _read_ascii(text_lines, pos: int, el: _Element, path: str):
    rows = text_lines[pos : pos + el.count]
    if len(rows) < el.count:
        raise ValueError(f"{path}: truncated: element '{el.name}' declares {el.count} rows, {len(rows)} present")
    lists = [p for p in el.props if isinstance(p[1], tuple)]
    if not lists:
        try:
            arr = np.array([r.split() for r in rows], dtype=float) if rows else np.zeros((0, len(el.props)))
        except ValueError as exc:
            raise ValueError(f"{path}: malformed '{el.name}' data: {exc}") from exc
        if arr.ndim != 2 or arr.shape[1] < len(el.props):
            raise ValueError(f"{path}: malformed '{el.name}' rows: expected {len(el.props)} values each")
        return {n: arr[:, i] for i, (n, _) in enumerate(el.props)}, pos + el.count
    if el.name != "face" or len(lists) != 1 or not isinstance(el.props[0][1], tuple):
        raise ValueError(f"{path}: ASCII list properties are supported as the first face property only")
    tris = np.empty((el.count, 3), dtype=np.int64)
    for i, r in enumerate(rows):
        tok = r.split()
        if not tok or tok[0] != "3" or len(tok) < 4:
            k = tok[0] if tok else "no"
            raise ValueError(f"{path}: face {i} has {k} vertices; only triangles are supported")
        try:
            tris[i] = [int(x) for x in tok[1:4]]
        except ValueError as exc:
            raise ValueError(f"{path}: face {i}: non-integer index in {r!r}") from exc
    return {lists[0][0]: tris}, pos + el.count


def read_ply(path: str):
    """Read a PLY file; returns ``(V, F, vertex_attributes)``."""
    with open(path, "rb") as fh:
        data = fh.read()
    fmt, elements, start = _parse_header(data, path)
    names = [e.name for e in elements]
    if "vertex" not in names:
        raise ValueError(f"{path}: PLY file has no 'vertex' element")
    got = {}
    if fmt == "ascii":
        lines = [ln for ln in data[start:].decode("ascii", errors="replace").splitlines() if ln.strip()]
        pos = 0
        for el in elements:
            got[el.name], pos = _read_ascii(lines, pos, el, path)
    else:
        endian = "<" if fmt == "binary_little_endian" else ">"
        buf, off = memoryview(data), start
        for el in elements:
            got[el.name], off = _read_binary(buf, off, el, endian, path)
    vert = got["vertex"]
    for c in "xyz":
        if c not in vert:
            raise ValueError(f"{path}: vertex element lacks property '{c}'")
    V = np.stack([np.asarray(vert[c], dtype=np.float64) for c in "xyz"], axis=1)
    F = np.zeros((0, 3), dtype=np.int64)
    if "face" in got:
        face = got["face"]
        key = "vertex_indices" if "vertex_indices" in face else ("vertex_index" if "vertex_index" in face else None)
        if key is None:
            raise ValueError(f"{path}: face element lacks 'vertex_indices'")
        F = np.asarray(face[key], dtype=np.int64).reshape(-1, 3)
    attrs = {k: np.array(v) for k, v in vert.items() if k not in ("x", "y", "z")}
    return V, F, attrs


def write_ply(path: str, V: np.ndarray, F: np.ndarray, vertex_attributes: dict | None = None) -> None:
    """Write binary little-endian PLY with double coordinates and extra vertex properties."""
    vertex_attributes = vertex_attributes or {}
    fields = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")]
    header_props = ["property double x", "property double y", "property double z"]
    for name, arr in vertex_attributes.items():
        arr = np.asarray(arr)
        if np.issubdtype(arr.dtype, np.integer):
            fields.append((name, "<i4"))
            header_props.append(f"property int {name}")
        else:
            fields.append((name, "<f8"))
            header_props.append(f"property double {name}")
    vdata = np.empty(V.shape[0], dtype=np.dtype(fields))
    for i, c in enumerate("xyz"):
        vdata[c] = V[:, i]
    for name, arr in vertex_attributes.items():
        vdata[name] = np.asarray(arr)
    fdata = np.empty(F.shape[0], dtype=np.dtype([("n", "u1"), ("i", "<i4", (3,))]))
    fdata["n"] = 3
    fdata["i"] = F
    header = "\n".join(
        ["ply", "format binary_little_endian 1.0", "comment written by meshrecon (units: mm)",
         f"element vertex {V.shape[0]}", *header_props,
         f"element face {F.shape[0]}", "property list uchar int vertex_indices", "end_header"]
    ) + "\n"
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(vdata.tobytes())
        fh.write(fdata.tobytes())
