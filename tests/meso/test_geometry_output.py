"""VTU round trips (read back with VTK's own XML reader and with meshio) and the mid-plane cut
of the facets."""

from __future__ import annotations

import base64
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest
from meshio.vtu._vtu import VtuReader

from ratescale.errors import InputError
from ratescale.meso.geometry import generate
from ratescale.report.figures_meso import midplane_segments, plot_midplane
from ratescale.report.vtk import write_cells_vtu, write_facets_vtu

UM = 1e-6


@pytest.fixture(scope="module")
def meso():
    return generate((50 * UM, 40 * UM, 10 * UM), 6 * UM, np.random.default_rng(5))


def _cell_data(path) -> dict:
    """Our own decoding of the CellData arrays (inline base64, UInt64 header)."""
    root = ET.parse(path).getroot()
    types = {"Float64": "<f8", "Int64": "<i8", "Int32": "<i4", "UInt8": "u1"}
    out = {}
    for da in root.iter("DataArray"):
        raw = base64.b64decode(da.text.strip())
        n = int(np.frombuffer(raw[:8], "<u8")[0])
        out[da.attrib["Name"]] = np.frombuffer(raw[8:8 + n], types[da.attrib["type"]])
    return out


def _polyhedron_volume(points, faces) -> float:
    # divergence theorem with the shoelace area vector of each (outward) face
    vol = 0.0
    for f in faces:
        p = points[f]
        area = 0.5 * np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)
        vol += p[0] @ area / 3.0
    return vol


def test_cells_vtu_reads_back_as_closed_outward_polyhedra(meso, tmp_path):
    path = write_cells_vtu(tmp_path / "cells.vtu", meso, {"nucleus": meso.nuclei})
    reader = VtuReader(str(path))
    np.testing.assert_allclose(reader.points, meso.cells["vertices"], rtol=0, atol=0)
    polys = [faces for block in reader.cells for faces in block.data]
    assert all(block.type.startswith("polyhedron") for block in reader.cells)
    assert len(polys) == meso.n_bodies
    data = _cell_data(path)
    body = data["body"]
    # cells are written in ascending vertex count; ``body`` is a permutation back to bodies
    np.testing.assert_array_equal(np.sort(body), np.arange(meso.n_bodies))
    vols = np.array([_polyhedron_volume(reader.points, faces) for faces in polys])
    np.testing.assert_allclose(vols, meso.volume[body], rtol=1e-9)
    np.testing.assert_array_equal(data["volume"], meso.volume[body])
    np.testing.assert_array_equal(data["nucleus"].reshape(-1, 3), meso.nuclei[body])
    on = np.zeros(meso.n_bodies, int)
    for idx in meso.on_face.values():
        on[idx] += 1
    np.testing.assert_array_equal(data["on_face"], on[body])
    assert on.max() == 3  # the corners


def test_cells_vtu_reads_back_with_meshio(meso, tmp_path):
    path = write_cells_vtu(tmp_path / "cells.vtu", meso, {"nucleus": meso.nuclei})
    mesh = meshio.read(path)
    assert sum(len(b.data) for b in mesh.cells) == meso.n_bodies
    assert len(mesh.cells) > 1  # several vertex counts: the case meshio splits into blocks
    for name in ("body", "volume", "on_face", "nucleus"):
        assert [len(d) for d in mesh.cell_data[name]] == [len(b.data) for b in mesh.cells]
    # the data sit on their own cells: each block's volumes are its polyhedra's volumes
    for block, vol, body in zip(mesh.cells, mesh.cell_data["volume"], mesh.cell_data["body"]):
        assert block.type == f"polyhedron{np.unique(np.hstack(block.data[0])).size}"
        geo = [_polyhedron_volume(mesh.points, faces) for faces in block.data]
        np.testing.assert_allclose(geo, vol, rtol=1e-9)
        np.testing.assert_array_equal(vol, meso.volume[body])


def _vtk_read(path):
    # VTK is a test dependency (pyproject `test` extra): ParaView is the target, so a missing
    # reader must fail the test, not skip it.
    import vtk

    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    return vtk, reader.GetOutput()


def _vtk_cell_measures(vtk, grid, which: str) -> np.ndarray:
    from vtk.util.numpy_support import vtk_to_numpy

    sizes = vtk.vtkCellSizeFilter()
    sizes.SetInputData(grid)
    sizes.Update()
    return vtk_to_numpy(sizes.GetOutput().GetCellData().GetArray(which))


def test_cells_vtu_reads_back_with_vtk(meso, tmp_path):
    path = write_cells_vtu(tmp_path / "cells.vtu", meso, {"nucleus": meso.nuclei})
    vtk, grid = _vtk_read(path)
    from vtk.util.numpy_support import vtk_to_numpy

    n = meso.n_bodies
    assert grid.GetNumberOfCells() == n
    assert {grid.GetCellType(k) for k in range(n)} == {vtk.VTK_POLYHEDRON}
    vol = _vtk_cell_measures(vtk, grid, "Volume")
    # the cells tile the specimen: their volumes (VTK's own) sum to D L b
    assert vol.sum() == pytest.approx(float(np.prod(meso.size)), rel=1e-9)
    assert vol.min() > 0  # outward faces everywhere
    cd = grid.GetCellData()
    for name in ("body", "volume", "on_face", "nucleus"):
        assert cd.GetArray(name).GetNumberOfTuples() == n
    np.testing.assert_allclose(vol, vtk_to_numpy(cd.GetArray("volume")), rtol=1e-9)
    body = vtk_to_numpy(cd.GetArray("body"))
    np.testing.assert_array_equal(vtk_to_numpy(cd.GetArray("nucleus")), meso.nuclei[body])


def test_facets_vtu_reads_back_with_vtk(meso, tmp_path):
    h = np.linspace(0.5, 1.5, meso.n_facets)
    path = write_facets_vtu(tmp_path / "facets.vtu", meso, {"h": h})
    vtk, grid = _vtk_read(path)
    from vtk.util.numpy_support import vtk_to_numpy

    assert grid.GetNumberOfCells() == meso.n_facets
    area = _vtk_cell_measures(vtk, grid, "Area")
    np.testing.assert_allclose(area, meso.facet_area, rtol=1e-9,
                               atol=1e-9 * np.median(meso.facet_area))
    np.testing.assert_array_equal(vtk_to_numpy(grid.GetCellData().GetArray("h")), h)


def test_facets_vtu_reads_back_with_meshio(meso, tmp_path):
    h = np.linspace(0.5, 1.5, meso.n_facets)
    path = write_facets_vtu(tmp_path / "facets.vtu", meso, {"h": h, "damage": 1 - h / 2})
    mesh = meshio.read(path)
    assert sum(len(b.data) for b in mesh.cells) == meso.n_facets
    assert all(b.type == "polygon" for b in mesh.cells)
    polys = [p for b in mesh.cells for p in b.data]  # meshio keeps the order, in blocks
    area = np.array([np.linalg.norm(0.5 * np.cross(mesh.points[p],
                                                   np.roll(mesh.points[p], -1, 0)).sum(0))
                     for p in polys])
    np.testing.assert_allclose(area, meso.facet_area, rtol=1e-9,
                               atol=1e-9 * np.median(meso.facet_area))
    np.testing.assert_array_equal(np.concatenate(mesh.cell_data["h"]), h)
    np.testing.assert_array_equal(np.concatenate(mesh.cell_data["body_j"]),
                                  meso.facet_bodies[:, 1])


def test_vtu_rejects_data_of_the_wrong_length(meso, tmp_path):
    with pytest.raises(InputError, match="expected"):
        write_facets_vtu(tmp_path / "f.vtu", meso, {"h": np.ones(3)})
    with pytest.raises(InputError, match="expected"):
        write_cells_vtu(tmp_path / "c.vtu", meso, {"x": np.ones(meso.n_bodies + 1)})


def test_midplane_segments_lie_on_facets_and_close_the_cells(meso):
    z = 0.5 * meso.size[2]
    facets, seg = midplane_segments(meso)
    assert seg.shape == (facets.size, 2, 2) and facets.size > 0
    assert np.all(np.diff(facets) > 0)
    # each endpoint lies in the facet's plane and equidistant from the facet's two nuclei
    i, j = meso.facet_bodies[facets].T
    for end in (0, 1):
        p = np.column_stack([seg[:, end], np.full(facets.size, z)])
        di = np.linalg.norm(p - meso.nuclei[i], axis=1)
        dj = np.linalg.norm(p - meso.nuclei[j], axis=1)
        np.testing.assert_allclose(di, dj, rtol=1e-9)
    # every facet whose vertices straddle the plane is cut (and no other)
    off = meso.facet_vertex_offsets
    zmin = np.minimum.reduceat(meso.facet_vertices[:, 2], off[:-1])
    zmax = np.maximum.reduceat(meso.facet_vertices[:, 2], off[:-1])
    np.testing.assert_array_equal(facets, np.flatnonzero((zmin < z) & (zmax > z)))


def test_plot_midplane_writes_a_png(meso, tmp_path):
    path = plot_midplane(meso, np.arange(meso.n_facets, dtype=float), tmp_path / "m.png",
                         title="test")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(InputError, match="facet_values"):
        plot_midplane(meso, np.ones(2), tmp_path / "bad.png")
