"""Voronoi specimens: exact partition of the box, Voronoi property, facets, mass matrices."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

import ratescale.meso.geometry as geometry
from ratescale.errors import InputError
from ratescale.meso.geometry import generate, tessellate
from ratescale.meso.structure import FACE_NAMES

UM = 1e-6
LMIN = 6 * UM


@pytest.fixture(scope="module",
                params=[(50, 50, 10, 1, (), "voro++"), (60, 40, 12, 7, (), "voro++"),
                        (50, 40, 10, 3, ("x1_min", "x1_max"), "voro++"),
                        (50, 50, 10, 1, (), "qhull"),
                        (50, 40, 10, 3, ("x1_min", "x1_max"), "qhull")],
                ids=["50x50x10", "60x40x12", "50x40x10-bare-x1", "50x50x10-qhull",
                     "50x40x10-bare-x1-qhull"])
def meso(request):
    # the bare ones have no nuclei on the loaded faces: their cells there are cut by the face
    D, L, b, seed, bare, backend = request.param
    return generate((D * UM, L * UM, b * UM), LMIN, np.random.default_rng(seed), bare_faces=bare,
                    tessellation=backend)


def polygon_area_vectors(meso):
    """Shoelace area vectors of all polygons in ``cells`` (independent of the generator's)."""
    c = meso.cells
    V, off, fv = c["vertices"], c["face_offsets"], c["face_vertices"]
    pid = np.repeat(np.arange(off.size - 1), np.diff(off))
    nxt = np.arange(1, fv.size + 1)
    nxt[off[1:] - 1] = off[:-1]
    cr = 0.5 * np.cross(V[fv], V[fv[nxt]])
    vec = np.zeros((off.size - 1, 3))
    for a in range(3):
        vec[:, a] = np.bincount(pid, cr[:, a], minlength=off.size - 1)
    return vec


def per_cell_sum(meso, values):
    """Sum of sign * values[polygon] over the faces of each cell, (n, ...)."""
    c = meso.cells
    cell = np.repeat(np.arange(meso.n_bodies), np.diff(c["cell_offsets"]))
    w = c["cell_face_sign"][:, None] * values[c["cell_faces"]].reshape(len(c["cell_faces"]), -1)
    out = np.zeros((meso.n_bodies, w.shape[1]))
    for k in range(w.shape[1]):
        out[:, k] = np.bincount(cell, w[:, k], minlength=meso.n_bodies)
    return out


def test_volumes_sum_to_specimen_volume(meso):
    assert meso.volume.sum() == pytest.approx(meso.specimen_volume, rel=1e-10)
    assert np.all(meso.volume > 0)


def test_cells_are_closed_and_divergence_volume_matches(meso):
    vec = polygon_area_vectors(meso)
    closure = per_cell_sum(meso, vec)
    scale = np.median(meso.facet_area)
    assert np.abs(closure).max() < 1e-9 * scale
    # divergence theorem V = (1/3) sum_f x_f . A_f, an independent volume per cell
    c = meso.cells
    V, off, fv = c["vertices"], c["face_offsets"], c["face_vertices"]
    pid = np.repeat(np.arange(off.size - 1), np.diff(off))
    first_vertex = V[fv[off[:-1]]]
    flux = np.einsum("ij,ij->i", first_vertex, vec) / 3.0
    vol = per_cell_sum(meso, flux)[:, 0]
    np.testing.assert_allclose(vol, meso.volume, rtol=1e-9)
    assert pid.size == fv.size


def test_faces_are_oriented_outward(meso):
    vec = polygon_area_vectors(meso)
    c = meso.cells
    cell = np.repeat(np.arange(meso.n_bodies), np.diff(c["cell_offsets"]))
    poly = c["cell_faces"]
    V, off, fv = c["vertices"], c["face_offsets"], c["face_vertices"]
    # every vertex of the face lies on the inner side of its outward plane through the nucleus
    mid = V[fv[off[:-1]]]
    outward = c["cell_face_sign"][:, None] * vec[poly]
    d = np.einsum("ij,ij->i", mid[poly] - meso.nuclei[cell], outward)
    assert d.min() > -1e-9 * np.median(meso.facet_area) * LMIN


def test_voronoi_property_every_vertex_is_nearest_to_its_own_nucleus(meso):
    c = meso.cells
    V, off, fv = c["vertices"], c["face_offsets"], c["face_vertices"]
    cell = np.repeat(np.arange(meso.n_bodies), np.diff(c["cell_offsets"]))
    poly = c["cell_faces"]
    counts = np.diff(off)[poly]
    ent_cell = np.repeat(cell, counts)
    ent_v = fv[np.repeat(off[:-1][poly], counts) + np.arange(counts.sum())
               - np.repeat(np.cumsum(counts) - counts, counts)]
    pts = V[ent_v]
    own = np.linalg.norm(pts - meso.nuclei[ent_cell], axis=1)
    nearest, _ = cKDTree(meso.nuclei).query(pts)
    assert np.all(own <= nearest + 1e-9 * LMIN)
    assert np.all(pts >= -1e-12 * LMIN) and np.all(pts <= meso.size + 1e-12 * LMIN)


def test_facet_frames_and_normals(meso):
    i, j = meso.facet_bodies.T
    assert np.all(i < j)
    d = meso.nuclei[j] - meso.nuclei[i]
    np.testing.assert_allclose(meso.facet_length, np.linalg.norm(d, axis=1), rtol=1e-14)
    n = meso.facet_frame[:, 0]
    np.testing.assert_allclose(n, d / meso.facet_length[:, None], atol=1e-14)
    # rows orthonormal and right-handed
    gram = np.einsum("kij,klj->kil", meso.facet_frame, meso.facet_frame)
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(meso.facet_frame), 1.0, atol=1e-13)
    # polygon normal (shoelace) is parallel to x_j - x_i, and its magnitude is the area
    vec = polygon_area_vectors(meso)[: meso.n_facets]
    # (absolute tolerance: the shoelace sum cancels in absolute coordinates for tiny facets)
    np.testing.assert_allclose(np.einsum("ij,ij->i", vec, n), meso.facet_area, rtol=1e-9,
                               atol=1e-9 * np.median(meso.facet_area))
    assert np.linalg.norm(np.cross(vec, n), axis=1).max() < 1e-9 * meso.facet_area.max()
    # the facet lies in the bisector plane of the two nuclei
    off = meso.facet_vertex_offsets
    pid = np.repeat(np.arange(meso.n_facets), np.diff(off))
    mid = 0.5 * (meso.nuclei[i] + meso.nuclei[j])
    dist = np.einsum("ij,ij->i", meso.facet_vertices - mid[pid], n[pid])
    assert np.abs(dist).max() < 1e-9 * LMIN
    dist_c = np.einsum("ij,ij->i", meso.facet_centroid - mid, n)
    assert np.abs(dist_c).max() < 1e-9 * LMIN
    assert meso.facet_vertices.shape[0] == off[-1]


def test_minimum_distance_and_counts(meso):
    assert not cKDTree(meso.nuclei).query_pairs(LMIN * (1 - 1e-12))
    g = meso.generation
    # every corner lies on an x1 face, so bare x1 faces leave none
    assert g["stage_counts"]["corners"] == (0 if g["bare_faces"] else 8)
    assert sum(g["stage_counts"].values()) == meso.n_bodies
    assert g["nucleus_density"] == pytest.approx(meso.n_bodies / meso.specimen_volume)
    # the memory check's estimate is an overestimate, but not a wild one
    est = geometry.estimated_bodies(meso.size, LMIN)
    assert meso.n_bodies <= est <= 2 * meso.n_bodies


def test_each_internal_facet_has_exactly_two_bodies(meso):
    c = meso.cells
    m = meso.n_facets
    assert len({tuple(p) for p in meso.facet_bodies}) == m
    np.testing.assert_array_equal(c["face_cells"][:m], meso.facet_bodies)
    assert np.all(c["face_boundary"][:m] == -1)
    assert np.all(c["face_cells"][m:, 1] == -1) and np.all(c["face_boundary"][m:] >= 0)
    cell = np.repeat(np.arange(meso.n_bodies), np.diff(c["cell_offsets"]))
    internal = c["cell_faces"] < m
    uses = np.bincount(c["cell_faces"][internal], minlength=m)
    assert np.all(uses == 2)
    f = c["cell_faces"][internal]
    s = c["cell_face_sign"][internal]
    owner = cell[internal]
    np.testing.assert_array_equal(owner[s > 0], meso.facet_bodies[f[s > 0], 0])
    np.testing.assert_array_equal(owner[s < 0], meso.facet_bodies[f[s < 0], 1])


def test_nuclei_on_faces_and_boundary_sets(meso):
    D, L, b = meso.size
    bounds = {"x1_min": (0, 0.0), "x1_max": (0, D), "x2_min": (1, 0.0), "x2_max": (1, L),
              "x3_min": (2, 0.0), "x3_max": (2, b)}
    vec = polygon_area_vectors(meso)
    c = meso.cells
    for k, name in enumerate(FACE_NAMES):
        axis, value = bounds[name]
        expected = np.flatnonzero(meso.nuclei[:, axis] == value)
        np.testing.assert_array_equal(meso.on_face[name], expected)
        if name in meso.generation["bare_faces"]:
            assert expected.size == 0  # cut cells of inner nuclei only
        else:
            assert expected.size >= 4  # at least the face's corners
        assert set(expected) <= set(meso.boundaries[name])
        faces = np.flatnonzero(c["face_boundary"] == k)
        # boundary faces tile the specimen face exactly
        area = np.linalg.norm(vec[faces], axis=1).sum()
        face_area = np.prod(np.delete(meso.size, axis))
        assert area == pytest.approx(face_area, rel=1e-10)
        np.testing.assert_array_equal(np.unique(c["face_cells"][faces, 0]),
                                      meso.boundaries[name])
        pts = c["vertices"][c["face_vertices"][np.concatenate(
            [np.arange(c["face_offsets"][f], c["face_offsets"][f + 1]) for f in faces])]]
        assert np.all(pts[:, axis] == value)


def test_mass_matrix_properties(meso):
    M = meso.mass
    np.testing.assert_allclose(M, np.transpose(M, (0, 2, 1)), atol=0, rtol=0)
    assert np.linalg.eigvalsh(M).min() > 0
    m = M[:, 0, 0]
    np.testing.assert_allclose(m, meso.density * meso.volume, rtol=1e-14)
    assert m.sum() == pytest.approx(meso.density * meso.specimen_volume, rel=1e-10)
    np.testing.assert_allclose(M[:, :3, :3], m[:, None, None] * np.eye(3), rtol=1e-14)
    # coupling block is [S]x with S = m (centroid - nucleus); the centroid lies in the box
    Sx = M[:, 3:, :3]
    S = np.stack([Sx[:, 2, 1], Sx[:, 0, 2], Sx[:, 1, 0]], axis=1)
    np.testing.assert_allclose(Sx, -np.transpose(Sx, (0, 2, 1)), atol=1e-30)
    centroid = meso.nuclei + S / m[:, None]
    assert np.all(centroid > 0) and np.all(centroid < meso.size)
    # parallel-axis: the inertia about the centroid is positive definite as well
    d = S / m[:, None]
    Jc = M[:, 3:, 3:] - m[:, None, None] * (np.einsum("ki,ki->k", d, d)[:, None, None]
                                            * np.eye(3) - np.einsum("ki,kj->kij", d, d))
    assert np.linalg.eigvalsh(Jc).min() > 0
    # nuclei on a face: their centroid is displaced inward, so the coupling is not zero
    on = meso.on_face["x3_min"]
    assert np.all(d[on, 2] > 0.05 * LMIN)


def box_mass(lo, hi, x, rho):
    """Analytic 6x6 mass matrix of the box [lo, hi] about the point x."""
    a, b = np.asarray(lo) - x, np.asarray(hi) - x
    vol = np.prod(b - a)
    first = vol * (a + b) / 2.0
    second = np.empty((3, 3))
    mean_sq = (a * a + a * b + b * b) / 3.0  # per-axis mean of r^2 over [a, b]
    for i in range(3):
        for j in range(3):
            second[i, j] = vol * (mean_sq[i] if i == j else (a[i] + b[i]) * (a[j] + b[j]) / 4.0)
    m, S, C = rho * vol, rho * first, rho * second
    J = np.trace(C) * np.eye(3) - C
    Sx = np.array([[0, -S[2], S[1]], [S[2], 0, -S[0]], [-S[1], S[0], 0]])
    M = np.zeros((6, 6))
    M[:3, :3] = m * np.eye(3)
    M[:3, 3:] = -Sx
    M[3:, :3] = Sx
    M[3:, 3:] = J
    return M


@pytest.mark.parametrize("backend", geometry.TESSELLATIONS)
def test_mass_exact_for_cubes_about_their_centres(backend):
    a = 4 * UM
    g = np.stack(np.meshgrid(*[np.arange(k) + 0.5 for k in (3, 2, 2)], indexing="ij"), -1)
    nuclei = g.reshape(-1, 3) * a
    meso = tessellate(nuclei, (3 * a, 2 * a, 2 * a), density=1000.0, tessellation=backend)
    assert meso.n_facets == 3 * 2 * 2 * 3 - (2 * 2 + 3 * 2 + 3 * 2)  # lattice neighbours
    for k, x in enumerate(meso.nuclei):
        expected = box_mass(x - a / 2, x + a / 2, x, 1000.0)
        np.testing.assert_allclose(meso.mass[k], expected, rtol=1e-12,
                                   atol=1e-12 * np.abs(expected).max())
    np.testing.assert_allclose(meso.facet_area, a * a, rtol=1e-12)
    assert meso.mass[0, 3, 3] == pytest.approx(1000.0 * a**5 / 6, rel=1e-12)


@pytest.mark.parametrize("backend", geometry.TESSELLATIONS)
def test_mass_exact_for_corner_cells_with_coupling(backend):
    size = np.array([8.0, 6.0, 4.0]) * UM
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float) * size
    meso = tessellate(corners, size, tessellation=backend)
    assert meso.volume.sum() == pytest.approx(np.prod(size), rel=1e-12)
    for k, x in enumerate(meso.nuclei):
        lo = np.where(x == 0, 0, size / 2)
        expected = box_mass(lo, lo + size / 2, x, geometry.DEFAULT_DENSITY)
        np.testing.assert_allclose(meso.mass[k], expected, rtol=1e-12,
                                   atol=1e-12 * np.abs(expected).max())
        assert np.abs(expected[3:, :3]).max() > 0  # corner nucleus: coupling is present
    for name in FACE_NAMES:
        assert meso.on_face[name].size == 4 and meso.boundaries[name].size == 4


def test_same_seed_same_specimen_and_tiles_do_not_matter(monkeypatch):
    size = (100 * UM, 70 * UM, 10 * UM)
    a = generate(size, LMIN, np.random.default_rng(11), tessellation="qhull")
    b = generate(size, LMIN, np.random.default_rng(11), tessellation="qhull")
    np.testing.assert_array_equal(a.nuclei, b.nuclei)
    np.testing.assert_array_equal(a.facet_bodies, b.facet_bodies)
    np.testing.assert_array_equal(a.mass, b.mass)
    monkeypatch.setattr(geometry, "_TILE_POINTS", 300)
    # a window margin far too small: the security-radius check must reject it and grow it
    monkeypatch.setattr(geometry, "_TILE_MARGIN", 0.25)
    calls = []
    window = geometry._window_polygons

    def counting(*args):
        result = window(*args)
        calls.append(result is None)
        return result

    monkeypatch.setattr(geometry, "_window_polygons", counting)
    c = generate(size, LMIN, np.random.default_rng(11), tessellation="qhull")
    assert any(calls) and not all(calls)
    np.testing.assert_array_equal(a.facet_bodies, c.facet_bodies)
    np.testing.assert_allclose(c.facet_area, a.facet_area, rtol=1e-10)
    np.testing.assert_allclose(c.mass, a.mass, rtol=1e-10, atol=1e-10 * np.abs(a.mass).max())
    assert c.volume.sum() == pytest.approx(c.specimen_volume, rel=1e-10)


@pytest.mark.parametrize("size,l_min,match", [
    ((50 * UM, 50 * UM, 5 * UM), 6 * UM, "smallest specimen dimension"),
    ((50 * UM, 50 * UM, 6 * UM), 6 * UM, "smallest specimen dimension"),
    ((50 * UM, -1 * UM, 10 * UM), 6 * UM, "positive"),
    ((50 * UM, 0.0, 10 * UM), 6 * UM, "positive"),
    ((50 * UM, float("nan"), 10 * UM), 6 * UM, "positive"),
    ((50 * UM, 50 * UM), 6 * UM, "three lengths"),
    ((50 * UM, 50 * UM, 10 * UM), 0.0, "l_min"),
    ((1.0, 1.0, 1.0), 6 * UM, "memory"),
])
def test_bad_input_raises_before_any_work(size, l_min, match):
    with pytest.raises(InputError, match=match):
        generate(size, l_min, np.random.default_rng(0))


def test_memory_check_names_the_specimen(monkeypatch):
    monkeypatch.setattr(geometry, "_available_memory", lambda: 10 * 2**20)
    with pytest.raises(InputError, match=r"GiB of memory.*available"):
        generate((400 * UM, 400 * UM, 10 * UM), LMIN, np.random.default_rng(0))


def test_rng_is_required():
    with pytest.raises(InputError, match="Generator"):
        generate((50 * UM, 50 * UM, 10 * UM), LMIN, 1)


@pytest.mark.parametrize("backend", geometry.TESSELLATIONS)
def test_lattice_with_nuclei_on_faces_edges_and_corners(backend):
    # every nucleus of a 4 x 3 x 2 lattice spanning the box lies on 0-3 faces: cells are
    # boxes of side 1 cut in half on each face they touch (a maximally degenerate Voronoi)
    a = 2 * UM
    g = np.stack(np.meshgrid(np.arange(4), np.arange(3), np.arange(2), indexing="ij"), -1)
    nuclei = g.reshape(-1, 3) * a
    size = np.array([3, 2, 1]) * a
    meso = tessellate(nuclei, size, tessellation=backend)
    assert meso.n_facets == 3 * 3 * 2 + 4 * 2 * 2 + 4 * 3 * 1
    for k, x in enumerate(meso.nuclei):
        lo = np.maximum(x - a / 2, 0)
        hi = np.minimum(x + a / 2, size)
        expected = box_mass(lo, hi, x, geometry.DEFAULT_DENSITY)
        np.testing.assert_allclose(meso.mass[k], expected, rtol=1e-12,
                                   atol=1e-12 * np.abs(expected).max())
    assert meso.on_face["x3_min"].size == 12 and meso.on_face["x1_max"].size == 6


@pytest.mark.parametrize("size,seed,bare", [
    ((100, 70, 10), 11, ()), ((60, 40, 12), 7, ()), ((50, 40, 10), 3, ("x1_min", "x1_max")),
    ((33.4, 20.1, 6.7), 2, ()),
])
def test_both_tessellations_give_the_same_specimen(size, seed, bare):
    """voro++ and Qhull: the same bodies, facets, polygons and order; values to rounding."""
    size = tuple(d * UM for d in size)
    q = generate(size, LMIN, np.random.default_rng(seed), bare_faces=bare, tessellation="qhull")
    v = generate(size, LMIN, np.random.default_rng(seed), bare_faces=bare, tessellation="voro++")
    assert (q.generation["tessellation"], v.generation["tessellation"]) == ("qhull", "voro++")
    np.testing.assert_array_equal(v.nuclei, q.nuclei)
    np.testing.assert_array_equal(v.facet_bodies, q.facet_bodies)
    np.testing.assert_array_equal(v.facet_vertex_offsets, q.facet_vertex_offsets)
    for key in ("face_offsets", "face_cells", "face_boundary", "cell_offsets", "cell_faces",
                "cell_face_sign"):
        np.testing.assert_array_equal(v.cells[key], q.cells[key], err_msg=key)
    for name in FACE_NAMES:
        np.testing.assert_array_equal(v.boundaries[name], q.boundaries[name])
        np.testing.assert_array_equal(v.on_face[name], q.on_face[name])
    np.testing.assert_array_equal(v.facet_frame, q.facet_frame)
    np.testing.assert_array_equal(v.facet_length, q.facet_length)
    np.testing.assert_allclose(v.volume, q.volume, rtol=1e-12)
    area = np.median(q.facet_area)
    np.testing.assert_allclose(v.facet_area, q.facet_area, rtol=1e-12, atol=1e-12 * area)
    np.testing.assert_allclose(v.facet_centroid, q.facet_centroid, rtol=0, atol=1e-12 * LMIN)
    scale = np.abs(q.mass).max(axis=(1, 2))[:, None, None]
    assert np.all(np.abs(v.mass - q.mass) <= 1e-12 * scale)
    # voro++'s copies of a vertex are merged: no two vertices of ``cells`` coincide
    assert not cKDTree(v.cells["vertices"]).query_pairs(1e-9 * LMIN)
    # the same polygons, possibly from another first vertex where a box face cut them
    off = q.facet_vertex_offsets
    for k in range(q.n_facets):
        a, b = v.facet_vertices[off[k]:off[k + 1]], q.facet_vertices[off[k]:off[k + 1]]
        shift = [np.abs(np.roll(a, r, axis=0) - b).max() for r in range(len(a))]
        assert min(shift) <= 1e-12 * LMIN, k


def test_voro_container_files_nuclei_on_the_upper_faces_into_a_block():
    # voro++ computes no cell for a point outside its blocks; the container's upper corner
    # must put x = box into the last block for every box, whatever the rounding
    rng = np.random.default_rng(0)
    for _ in range(2000):
        box = rng.uniform(1.01, 300.0, 3) * np.array([1.0, 1.0, rng.uniform(0.01, 1.0)])
        n = int(rng.integers(8, 200_000))
        blocks, upper = geometry._voro_container(box, n)
        nx = blocks.astype(float)
        assert np.all(upper > box) and np.all(upper - box <= 1e-12 * box)
        assert np.all(box * (nx / upper) < nx) and np.all(box * (1.0 / (upper / nx)) < nx)


def test_tessellation_choice_environment_and_fallback(monkeypatch):
    size = (40 * UM, 30 * UM, 10 * UM)
    assert generate(size, LMIN, np.random.default_rng(1)).generation["tessellation"] == \
        geometry.DEFAULT_TESSELLATION
    monkeypatch.setenv("RATESCALE_TESSELLATION", "qhull")
    assert generate(size, LMIN, np.random.default_rng(1)).generation["tessellation"] == "qhull"
    monkeypatch.setenv("RATESCALE_TESSELLATION", "delaunay")
    with pytest.raises(InputError, match="tessellation 'delaunay'"):
        generate(size, LMIN, np.random.default_rng(1))
    monkeypatch.delenv("RATESCALE_TESSELLATION")
    with pytest.raises(InputError, match="allowed"):
        tessellate(np.array([[0, 0, 0], [1.0, 1, 1]]) * UM, (2 * UM,) * 3, tessellation="x")
    # without multivoro the default falls back to Qhull; asking for voro++ is an error
    import sys

    monkeypatch.setitem(sys.modules, "multivoro", None)
    assert generate(size, LMIN, np.random.default_rng(1)).generation["tessellation"] == "qhull"
    with pytest.raises(InputError, match="multivoro"):
        generate(size, LMIN, np.random.default_rng(1), tessellation="voro++")
