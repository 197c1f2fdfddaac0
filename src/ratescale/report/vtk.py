"""VTU output of a mesostructure for ParaView: polyhedral cells and facet polygons.

A small VTK XML writer (UnstructuredGrid, inline base64 binary, UInt64 headers): the
polyhedra use the VTK_POLYHEDRON (42) layout with ``faces``/``faceoffsets`` arrays. Both files
are read by VTK's ``vtkXMLUnstructuredGridReader`` (what ParaView uses) and by ``meshio.read``;
the tests check both. meshio's own writer would need a Python list per polyhedron, too slow
for 3 x 10^4 cells.

meshio (5.3) splits polyhedra into blocks by vertex count (``polyhedron10``, ...) in the order
the counts first appear, but splits the cell data by vertex count in ascending order; the two
agree only when the cells come in ascending vertex count. ``write_cells_vtu`` therefore writes
the cells in that order (stable), and the ``body`` array gives each cell's body index.
"""

from __future__ import annotations

import base64
import os
import pathlib

import numpy as np

from ratescale.errors import InputError

VTK_POLYGON = 7
VTK_POLYHEDRON = 42

_VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32",
              np.dtype(np.int64): "Int64", np.dtype(np.int32): "Int32",
              np.dtype(np.uint8): "UInt8", np.dtype(np.int8): "Int8"}


def _data_array(name: str, values: np.ndarray, ncomp: int | None = None) -> str:
    values = np.ascontiguousarray(values)
    if values.dtype == np.bool_:
        values = values.astype(np.uint8)
    if values.dtype not in _VTK_TYPES:
        values = values.astype(np.float64 if values.dtype.kind == "f" else np.int64)
    if ncomp is None:
        ncomp = 1 if values.ndim == 1 else int(np.prod(values.shape[1:]))
    raw = values.tobytes()
    payload = base64.b64encode(np.array([len(raw)], dtype=np.uint64).tobytes() + raw)
    # NumberOfComponents only when > 1: VTK's default is 1, and meshio reshapes to 2-D when
    # it is given, which breaks its reading of the polyhedron ``faces`` stream
    comp = f'NumberOfComponents="{ncomp}" ' if ncomp > 1 else ""
    return (f'<DataArray type="{_VTK_TYPES[values.dtype]}" Name="{name}" {comp}'
            'format="binary">\n'
            + payload.decode("ascii") + "\n</DataArray>\n")


def _check_cell_data(data: dict | None, count: int, what: str) -> dict:
    out = {}
    for name, values in (data or {}).items():
        arr = np.asarray(values)
        if arr.shape[:1] != (count,):
            raise InputError(f"{what} data {name!r} has shape {arr.shape}; expected ({count}, ...)"
                             f" (one value per {what})")
        if not str(name).replace("_", "").isalnum():
            raise InputError(f"{what} data name {name!r} must be alphanumeric")
        out[str(name)] = arr.reshape(count, -1) if arr.ndim > 2 else arr
    return out


def _write_grid(path, points, cells_xml: str, n_cells: int, cell_data: dict) -> pathlib.Path:
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    parts = [
        '<?xml version="1.0"?>\n',
        '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">\n<UnstructuredGrid>\n',
        f'<Piece NumberOfPoints="{points.shape[0]}" NumberOfCells="{n_cells}">\n',
        "<Points>\n", _data_array("Points", points.astype("<f8"), 3), "</Points>\n",
        "<Cells>\n", cells_xml, "</Cells>\n",
    ]
    if cell_data:
        parts.append("<CellData>\n")
        for name, values in cell_data.items():
            parts.append(_data_array(name, values))
        parts.append("</CellData>\n")
    parts.append("</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.writelines(parts)
    os.replace(tmp, path)
    return path


def write_cells_vtu(path, meso, cell_data: dict | None = None) -> pathlib.Path:
    """Write the Voronoi cells as VTK polyhedra.

    Parameters
    ----------
    path : path-like
        Output ``.vtu`` file.
    meso : Mesostructure
        Needs ``meso.cells`` (from ``meso.geometry``).
    cell_data : dict[str, (n,) or (n, k) array], optional
        Per-body values; ``volume`` [m^3], ``body`` (index) and ``on_face`` (number of specimen
        faces the nucleus lies on) are always written. The cells are written in ascending
        vertex count (see the module docstring); ``body`` maps each back to its body.

    Returns
    -------
    pathlib.Path
    """
    c = meso.cells
    if not c or "cell_faces" not in c:
        raise InputError("this mesostructure has no cell polyhedra (meso.cells is empty)")
    n = meso.n_bodies
    data = {"body": np.arange(n, dtype=np.int64), "volume": meso.volume,
            "on_face": sum(np.isin(np.arange(n), v) for v in meso.on_face.values())
            .astype(np.int32) if meso.on_face else np.zeros(n, np.int32)}
    data.update(_check_cell_data(cell_data, n, "cell"))
    off, fv = c["face_offsets"], c["face_vertices"]
    cell = np.repeat(np.arange(n), np.diff(c["cell_offsets"]))
    poly, sign = c["cell_faces"], c["cell_face_sign"]
    k = np.diff(off)[poly]  # vertices of each (cell, face) incidence
    # face vertices, reversed where the face is inward for this cell (VTK wants outward)
    local = np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)
    kk = np.repeat(k, k)
    local = np.where(np.repeat(sign, k) > 0, local, kk - 1 - local)
    ent = fv[np.repeat(off[:-1][poly], k) + local]
    # faces stream per cell: [n_faces, k_0, ids_0..., k_1, ids_1, ...]
    nfaces = np.diff(c["cell_offsets"])
    per_cell = 1 + np.bincount(cell, 1 + k, minlength=n).astype(np.int64)
    faceoffsets = np.cumsum(per_cell)
    start_cell = faceoffsets - per_cell
    stream = np.empty(int(faceoffsets[-1]), dtype=np.int64)
    stream[start_cell] = nfaces
    # position of each incidence's count inside the stream
    inc_rank_len = 1 + k
    before = np.cumsum(inc_rank_len) - inc_rank_len  # global exclusive sum
    first_inc = c["cell_offsets"][:-1]
    cell_base = before[np.minimum(first_inc, before.size - 1)]
    pos = start_cell[cell] + 1 + before - cell_base[cell]
    stream[pos] = k
    stream[np.repeat(pos + 1, k) + np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)] = ent
    # connectivity: the distinct points of each cell
    key = np.unique(np.repeat(cell, k).astype(np.int64) * c["vertices"].shape[0] + ent)
    conn_cell, conn = key // c["vertices"].shape[0], key % c["vertices"].shape[0]
    n_points = np.bincount(conn_cell, minlength=n)
    # ascending vertex count, the order in which meshio attaches cell data (module docstring)
    order = np.argsort(n_points, kind="stable")
    conn, offsets = _ragged_take(conn, n_points, order)
    stream, faceoffsets = _ragged_take(stream, per_cell, order)
    cells_xml = (_data_array("connectivity", conn) + _data_array("offsets", offsets)
                 + _data_array("types", np.full(n, VTK_POLYHEDRON, np.uint8))
                 + _data_array("faces", stream) + _data_array("faceoffsets", faceoffsets))
    return _write_grid(path, c["vertices"], cells_xml, n,
                       {name: values[order] for name, values in data.items()})


def _ragged_take(values: np.ndarray, lengths: np.ndarray, order: np.ndarray):
    """Segments of ``values`` (consecutive, of ``lengths``) concatenated in ``order``.

    Returns the values and the end offset of each segment in the new layout.
    """
    starts = np.cumsum(lengths) - lengths
    taken = lengths[order]
    ends = np.cumsum(taken)
    # new position p of segment s maps to old position starts[s] + (p - new start of s)
    shift = np.repeat(starts[order] - (ends - taken), taken)
    return values[np.arange(shift.size) + shift], ends


def write_facets_vtu(path, meso, facet_data: dict | None = None) -> pathlib.Path:
    """Write the internal facets as VTK polygons with per-facet data.

    Parameters
    ----------
    path : path-like
        Output ``.vtu`` file.
    meso : Mesostructure
        Uses ``facet_vertices``/``facet_vertex_offsets`` only.
    facet_data : dict[str, (m,) or (m, k) array], optional
        Per-facet values, e.g. ``{"h": h, "damage": omega}``; ``area`` [m^2], ``length``
        (l_ij) [m] and ``body_i``/``body_j`` are always written.

    Returns
    -------
    pathlib.Path
    """
    m = meso.n_facets
    data = {"area": meso.facet_area, "length": meso.facet_length,
            "body_i": meso.facet_bodies[:, 0].astype(np.int64),
            "body_j": meso.facet_bodies[:, 1].astype(np.int64)}
    data.update(_check_cell_data(facet_data, m, "facet"))
    off = np.asarray(meso.facet_vertex_offsets, dtype=np.int64)
    cells_xml = (_data_array("connectivity", np.arange(off[-1], dtype=np.int64))
                 + _data_array("offsets", off[1:])
                 + _data_array("types", np.full(m, VTK_POLYGON, np.uint8)))
    return _write_grid(path, meso.facet_vertices, cells_xml, m, data)
