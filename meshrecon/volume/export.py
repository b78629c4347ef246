"""Writers of a volumetric myocardium: VTU and XDMF (meshio), openCARP ``.pts/.elem/.lon/.surf/.vtx``.

VTU / XDMF (millimetres, world frame): the tetrahedra with cell data ``fibre``, ``sheet``,
``sheet_normal``, ``aha``, ``helix_deg`` and point data ``transmural``, ``apicobasal``, ``height``,
``circumferential_deg``; the boundary triangles with ``facet_tag`` in ``*_facets.vtu`` /
``*_facets.xdmf`` beside it (each XDMF with its data in the ``.h5`` of the same name).

openCARP (its units: micrometres, as its meshes are): ``NAME.pts`` (node count, then x y z),
``NAME.elem`` (element count, then ``Tt n0 n1 n2 n3 region`` with the AHA segment as region),
``NAME.lon`` (``2``, then per element fibre and sheet), ``NAME.surf`` (per tag: ``NAME_TAG.surf``,
``Tr a b c``) and ``NAME_TAG.vtx`` (the tag's nodes, ``intra``).
"""

from __future__ import annotations

import os

import numpy as np

from .tetmesh import FACET_TAGS

__all__ = ["FORMATS", "write_volume", "write_moving_volume", "MICROMETRES_PER_MM"]

FORMATS = ("vtu", "xdmf", "carp")
MICROMETRES_PER_MM = 1000.0


def _coordinate_data(coords) -> dict:
    """The per-node coordinates as meshio point data."""
    return {"transmural": coords.transmural, "apicobasal": coords.apicobasal, "height": coords.height,
            "circumferential_deg": coords.circumferential_deg}


def _meshio_meshes(mesh, coords, fibres):
    import meshio

    point_data = _coordinate_data(coords)
    cell_data = {"aha": [coords.aha.astype(np.int32)]}
    if fibres is not None:
        cell_data.update(fibre=[fibres.f], sheet=[fibres.s], sheet_normal=[fibres.n], helix_deg=[fibres.helix_deg])
    vol = meshio.Mesh(mesh.X, [("tetra", mesh.T.astype(np.int64))], point_data=point_data, cell_data=cell_data)
    surf = meshio.Mesh(mesh.X, [("triangle", mesh.facets.astype(np.int64))],
                       cell_data={"facet_tag": [mesh.facet_tags.astype(np.int32)]})
    return vol, surf


def _write_meshio(m, path, fmt):
    import meshio

    # XDMF: the light XML beside its heavy data in NAME.h5 (what FEniCS/dolfinx read)
    meshio.write(path, m, file_format=fmt)
    return [path] + ([os.path.splitext(path)[0] + ".h5"] if fmt == "xdmf" else [])


def _write_text(path, header, rows_fmt, rows):
    with open(path, "w", encoding="ascii") as fh:
        fh.write(header)
        np.savetxt(fh, rows, fmt=rows_fmt)
    return path


def _write_carp(mesh, coords, fibres, folder, name):
    written = []
    X = mesh.X * MICROMETRES_PER_MM
    written.append(_write_text(os.path.join(folder, f"{name}.pts"), f"{X.shape[0]}\n", "%.3f", X))
    elem = np.column_stack([mesh.T, coords.aha]).astype(np.int64)
    written.append(_write_text(os.path.join(folder, f"{name}.elem"), f"{elem.shape[0]}\n", "Tt %d %d %d %d %d", elem))
    if fibres is not None:
        written.append(_write_text(os.path.join(folder, f"{name}.lon"), "2\n", "%.6f",
                                   np.column_stack([fibres.f, fibres.s])))
    for tag_name, tag in FACET_TAGS.items():
        tri = mesh.facets[mesh.facet_tags == tag]
        if not tri.size:
            continue
        written.append(_write_text(os.path.join(folder, f"{name}_{tag_name}.surf"), f"{tri.shape[0]}\n", "Tr %d %d %d",
                                   tri))
        nodes = np.unique(tri)
        written.append(_write_text(os.path.join(folder, f"{name}_{tag_name}.vtx"), f"{nodes.size}\nintra\n", "%d",
                                   nodes))
    return written


def write_volume(mesh, coords, fibres, folder: str, formats=("vtu",), name: str = "myocardium") -> list:
    """Write ``mesh`` with its coordinates and fibres in ``formats`` into ``folder``; return the paths.

    ``folder`` should be new: :func:`meshrecon.volume.write_volume_outputs` builds it under a
    hidden name and renames it when every file is written, which makes the set atomic.
    """
    from .._validate import as_choice

    formats = list(FORMATS) if "all" in formats else list(formats)
    for f in formats:
        as_choice(f, "--format", FORMATS)
    written = []
    vol, surf = _meshio_meshes(mesh, coords, fibres) if {"vtu", "xdmf"} & set(formats) else (None, None)
    for fmt in ("vtu", "xdmf"):
        if fmt in formats:
            written += _write_meshio(vol, os.path.join(folder, f"{name}.{fmt}"), fmt)
            written += _write_meshio(surf, os.path.join(folder, f"{name}_facets.{fmt}"), fmt)
    if "carp" in formats:
        written += _write_carp(mesh, coords, fibres, folder, name)
    return written


def write_moving_volume(motion, coords, fibres, folder: str, name: str = "myocardium") -> list:
    """Every frame of a :class:`~meshrecon.volume.motion.MovingTetMesh` as a VTU, a ParaView ``.pvd``
    series of them, and ``cycle_volume.npz`` (``nodes (k, n, 3)``, ``tets``, ``frames``, ``reference_frame``,
    ``facets``, ``facet_tags``, ``surface_nodes`` and the subdivision ``levels`` of the fitted surface)."""
    import meshio

    from .motion import deformation_gradients, push_forward

    ref = motion.reference
    os.mkdir(os.path.join(folder, "frames"))
    written, entries = [], []
    for k, frame in enumerate(motion.frames):
        Xk = motion.X[k]
        point_data = {**_coordinate_data(coords), "displacement": Xk - ref.X}
        cell_data = {"aha": [coords.aha.astype(np.int32)]}
        if fibres is not None:
            Fe = deformation_gradients(ref.X, Xk, ref.T)
            cell_data.update(fibre=[push_forward(Fe, fibres.f)], fibre_reference=[fibres.f],
                             stretch_along_fibre=[np.linalg.norm(np.einsum("mij,mj->mi", Fe, fibres.f), axis=1)])
        rel = os.path.join("frames", f"{name}_{int(frame):03d}.vtu")
        meshio.write(os.path.join(folder, rel), meshio.Mesh(Xk, [("tetra", ref.T.astype(np.int64))],
                                                            point_data=point_data, cell_data=cell_data))
        written.append(os.path.join(folder, rel))
        entries.append(f'    <DataSet timestep="{int(frame)}" part="0" file="{rel}"/>')
    pvd = os.path.join(folder, f"{name}.pvd")
    with open(pvd, "w", encoding="ascii") as fh:
        fh.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                 + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    npz = os.path.join(folder, "cycle_volume.npz")
    np.savez(npz, nodes=motion.X, tets=ref.T, frames=motion.frames,
             reference_frame=int(motion.frames[motion.reference_index]), facets=ref.facets, facet_tags=ref.facet_tags,
             surface_nodes=ref.surface_nodes, levels=ref.levels)
    return written + [pvd, npz]
