"""Random 3D Voronoi specimens: nuclei, cells cut at the box faces, facets, mass matrices.

``generate(size, l_min, rng)`` places nuclei by random sequential addition (corners, edges,
faces, interior; :mod:`ratescale.meso._nuclei`) and calls ``tessellate``, which works for any
nuclei in the box. Two backends (``tessellation=``) compute the same cells:

**voro++** (default; ``multivoro``, BSD-licensed bindings of voro++) computes each cell on its
own: the box, cut by the bisector planes of nearby nuclei until no farther nucleus can cut
it. A nucleus on a face sits on the container wall and its cell is cut there, so the wall
faces are the boundary faces. The copies of a vertex in the cells around it are merged
(``_polyhedra.cell_polygons``), each facet is taken once (from its lower cell) and its
vertices are put in the order of step 3 below.

**qhull** (``scipy.spatial.Voronoi``; the code of the shipped records, bit for bit):

1. Mirror the nuclei across the six faces. A nucleus that lies on a face is its own mirror
   across it and is not duplicated. For a nucleus off a face, its cell in the Voronoi diagram
   of the augmented set is exactly its cell in the box (a mirror image is never closer to a
   point of the box than its original), and the Voronoi ridge between it and its own mirror is
   its boundary face on that plane.
2. ``scipy.spatial.Voronoi`` (Qhull) of the augmented set, in tiles of ~3 000 points with a
   checked security margin. Ridges between two originals are the internal facets; ridges
   between an original and its own mirror are boundary faces; ridges between an original and
   another nucleus's mirror have zero area inside the box and are dropped. Qhull is most of
   the cost here: ~0.15 s per tile, 2/3 of the set-up at 800 um.
3. Each polygon's vertices are sorted counter-clockwise about its normal; a nucleus on a face
   has a cell that straddles the face: every polygon is clipped by the six planes (a no-op
   for the others) and the cut section becomes a boundary face ("cap").

Then, for both:

4. Areas, area centroids, frames, and the 6x6 mass matrices from a tetrahedral decomposition of
   every cell over all its faces (spec §5); polygons of zero area are dropped, facets are
   ordered by body pair and boundary faces by (body, face).

The two give the same bodies, facets, polygons (vertex counts) and order; the values differ by
rounding (relative 1e-13 on volumes, masses and areas at 800 um, docs/geometry.md "Cost"), and
a polygon cut by a box face may start at another vertex. All geometry is computed in units of
l_min and converted to SI at the end.

Layout of ``Mesostructure.cells``
---------------------------------
``vertices`` (P, 3) float [m]
    All polyhedron vertices, shared between cells.
``face_offsets`` (F + 1,) int, ``face_vertices`` (K,) int
    Polygon f has the ordered vertex ids ``face_vertices[face_offsets[f]:face_offsets[f+1]]``.
    The first m polygons are the internal facets in facet order, oriented counter-clockwise
    about n (from body i to body j); the others are boundary faces, oriented outward.
``face_cells`` (F, 2) int
    (i, j) for facet f < m; (i, -1) for a boundary face of cell i.
``face_boundary`` (F,) int
    -1 for internal facets, else the index into ``FACE_NAMES`` of the specimen face.
``cell_offsets`` (n + 1,) int, ``cell_faces`` (S,) int, ``cell_face_sign`` (S,) int
    Cell c is bounded by the polygons ``cell_faces[cell_offsets[c]:cell_offsets[c+1]]``; the
    sign is +1 where the polygon's orientation is outward for c and -1 where it is inward.
"""

from __future__ import annotations

import itertools
import logging
import math

import numpy as np
from scipy.spatial import Voronoi

from ratescale.errors import InputError
from ratescale.meso import _nuclei, _polyhedra
from ratescale.meso.structure import FACE_NAMES, Mesostructure

log = logging.getLogger(__name__)

DEFAULT_DENSITY = 3260.0  # kg/m^3, AlN handbook value (spec §5, free choice)

# Relative tolerance (units of l_min) below which a vertex counts as lying on a box face, and
# below which a polygon's area counts as zero (Qhull's output is accurate to ~1e-13 here).
_PLANE_TOL = 1e-9
_AREA_TOL = 1e-12
_AXIS_NORMAL = np.array([[-1.0, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]])
_GHOST = -2  # polygon kind: ridge with another nucleus's mirror (cutting aid, then dropped)

# Qhull tiles: mirrored points per tile core, and the initial window margin [l_min] (grown
# until the security-radius check passes)
_TILE_POINTS = 3_000
_TILE_MARGIN = 3.0

# Peak bytes per body of `generate` for the memory check before any work: 13.5 kB measured
# above the import baseline on the 800 um specimen (benchmarks/bench_geometry.py, 31.5k
# bodies, 426 MB), times 1.5 as a margin.
_BYTES_PER_BODY = 20_000

#: Tessellation backends: "voro++" (``multivoro``, cell by cell; the default) and "qhull"
#: (``scipy.spatial.Voronoi`` of the nuclei and their mirror images, in tiles: what made the
#: shipped records, bit for bit). The environment variable
#: ``RATESCALE_TESSELLATION`` overrides the default, e.g. to rerun an old record exactly.
TESSELLATIONS = ("voro++", "qhull")
DEFAULT_TESSELLATION = "voro++"


def _tessellation(name) -> str:
    """The backend to use: ``name``, else $RATESCALE_TESSELLATION, else the default."""
    import os

    explicit = name is not None
    if name is None:
        name = os.environ.get("RATESCALE_TESSELLATION", "").strip() or DEFAULT_TESSELLATION
    if name not in TESSELLATIONS:
        raise InputError(f"tessellation {name!r}: allowed {', '.join(TESSELLATIONS)}")
    if name == "voro++":
        try:
            import multivoro  # noqa: F401
        except ImportError:
            if explicit:
                raise InputError("tessellation 'voro++' needs the multivoro package "
                                 "(pip install multivoro)") from None
            log.warning("multivoro is not installed: tessellating with Qhull instead")
            return "qhull"
    return name


def _check_inputs(size, l_min, density, max_rejections) -> np.ndarray:
    try:
        size = np.asarray(size, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"size {size!r} must be three lengths (D, L, b) in metres") from None
    if size.size != 3:
        raise InputError(f"size {size.tolist()} must be three lengths (D, L, b) in metres")
    if not np.all(np.isfinite(size)) or np.any(size <= 0):
        raise InputError(f"size {size.tolist()} m: every dimension must be positive and finite")
    if not (isinstance(l_min, (int, float, np.floating)) and math.isfinite(l_min) and l_min > 0):
        raise InputError(f"l_min {l_min!r} must be a positive length in metres")
    if l_min >= size.min():
        raise InputError(f"l_min = {l_min:g} m must be smaller than the smallest specimen "
                         f"dimension {size.min():g} m")
    if not (math.isfinite(density) and density > 0):
        raise InputError(f"density {density!r} must be positive (kg/m^3)")
    if int(max_rejections) != max_rejections or max_rejections < 1:
        raise InputError(f"max_rejections {max_rejections!r} must be a positive integer")
    return size


def estimated_bodies(size, l_min) -> float:
    """Rough nucleus count of a near-saturated RSA specimen (used for the memory check).

    Saturation densities of RSA with exclusion distance l_min: 0.75/l_min^3 in 3-D (jamming
    fraction 0.38 of spheres of diameter l_min), 0.70/l_min^2 on the faces (0.547 of discs),
    0.75/l_min on the edges (Renyi's 0.7476). The volume term ignores the exclusion by face
    nuclei, so this overestimates thin specimens (48.5k against 31.5k at 800 x 800 x 10 um).
    """
    D, L, b = np.asarray(size, float) / l_min
    return 0.75 * D * L * b + 0.70 * 2 * (D * L + D * b + L * b) + 0.75 * 4 * (D + L + b) + 8


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _check_memory(size, l_min) -> None:
    need = estimated_bodies(size, l_min) * _BYTES_PER_BODY
    have = _available_memory()
    if have is not None and need > have:
        raise InputError(
            f"specimen {np.asarray(size).tolist()} m with l_min = {l_min:g} m needs about "
            f"{estimated_bodies(size, l_min):.3g} bodies and {need / 2**30:.1f} GiB of memory; "
            f"this machine has {have / 2**30:.1f} GiB available")


def generate(size=(100e-6, 100e-6, 10e-6), l_min: float = 6e-6,
             rng: np.random.Generator | None = None, density: float = DEFAULT_DENSITY,
             max_rejections: int = 10_000, bare_faces=(),
             tessellation: str | None = None) -> Mesostructure:
    """Random Voronoi specimen D x L x b with RSA nuclei at minimum distance ``l_min``.

    Parameters
    ----------
    size : (3,) float
        Specimen dimensions (D, L, b) [m]; the specimen is [0, D] x [0, L] x [0, b].
    l_min : float
        Minimum distance between nuclei [m]; must be below the smallest dimension.
    rng : numpy.random.Generator
        Source of all randomness (required).
    density : float
        Mass density [kg/m^3].
    max_rejections : int
        Consecutive rejected candidates that end each RSA stage (per edge, per face, interior).
    bare_faces : iterable of str
        Names from ``FACE_NAMES`` of faces that get no nuclei (nor do the corners and edges in
        them): the cells next to such a face belong to nuclei inside the box and are cut by it,
        as grains are by a machined surface. Default none (spec §9 resolution 1).
    tessellation : {"voro++", "qhull"}, optional
        Backend of the Voronoi cells (``TESSELLATIONS``); default $RATESCALE_TESSELLATION or
        ``DEFAULT_TESSELLATION``. Both give the same cells, facets and order; the values
        differ by rounding (docs/geometry.md, "Cost").

    Returns
    -------
    Mesostructure
        With ``generation`` holding the achieved counts, the nucleus density and the
        backend.

    Raises
    ------
    InputError
        Non-positive sizes, l_min >= the smallest dimension, or a specimen too large for the
        available memory; raised before any work.
    """
    size = _check_inputs(size, l_min, density, max_rejections)
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    bare = tuple(bare_faces)
    unknown = [f for f in bare if f not in FACE_NAMES]
    if unknown:
        raise InputError(f"bare_faces {unknown!r}: allowed {', '.join(FACE_NAMES)}")
    _check_memory(size, l_min)
    backend = _tessellation(tessellation)
    scaled, placement = _nuclei.place_nuclei(size / l_min, rng, int(max_rejections),
                                             [FACE_NAMES.index(f) for f in bare])
    nuclei = scaled * l_min
    meso = _tessellate_scaled(scaled, size / l_min, l_min, density, backend)
    n = nuclei.shape[0]
    generation = {
        "l_min": float(l_min),
        "max_rejections": int(max_rejections),
        "bare_faces": [f for f in FACE_NAMES if f in bare],
        "stage_counts": dict(placement.stage_counts),
        "stage_candidates": dict(placement.stage_candidates),
        "n_bodies": n,
        "nucleus_density": n / float(np.prod(size)),  # 1/m^3
        "tessellation": backend,
    }
    log.info("generated %d bodies, %d facets, nucleus density %.4g um^-3 (%s)",
             n, meso.n_facets, generation["nucleus_density"] * 1e-18,
             ", ".join(f"{k} {v}" for k, v in placement.stage_counts.items()))
    return _replace(meso, generation=generation)


def _replace(meso: Mesostructure, **changes) -> Mesostructure:
    import dataclasses

    return dataclasses.replace(meso, **changes)


def tessellate(nuclei: np.ndarray, size, density: float = DEFAULT_DENSITY,
               tessellation: str | None = None) -> Mesostructure:
    """Voronoi mesostructure of given nuclei in the box [0, size], cells cut at its faces.

    Parameters
    ----------
    nuclei : (n, 3) float
        Distinct nucleus positions inside the closed box [m]. A coordinate closer to a face
        than 1e-9 times the smallest nucleus distance is put exactly on it (the nucleus is then
        "on" that face).
    size : (3,) float
        Box dimensions [m].
    density : float
        Mass density [kg/m^3].
    tessellation : {"voro++", "qhull"}, optional
        As for :func:`generate`.
    """
    size = np.asarray(size, dtype=float)
    nuclei = np.asarray(nuclei, dtype=float)
    if nuclei.ndim != 2 or nuclei.shape[1] != 3 or nuclei.shape[0] < 2:
        raise InputError(f"nuclei must be an (n, 3) array with n >= 2, got {nuclei.shape}")
    if np.any(nuclei < -1e-12 * size) or np.any(nuclei > size * (1 + 1e-12)):
        raise InputError("nuclei must lie inside the box [0, size]")
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(nuclei).query(nuclei, k=2)
    scale = float(dist[:, 1].min())
    if scale <= 0:
        raise InputError("nuclei must be distinct")
    return _tessellate_scaled(nuclei / scale, size / scale, scale, density,
                              _tessellation(tessellation))


def _tessellate_scaled(x, box, scale, density, tessellation) -> Mesostructure:
    """Tessellation in units of ``scale`` (x, box dimensionless); returns SI arrays."""
    x = x.copy()
    n = x.shape[0]
    tol = _PLANE_TOL
    for a in range(3):
        x[np.abs(x[:, a]) <= tol, a] = 0.0
        x[np.abs(x[:, a] - box[a]) <= tol, a] = box[a]
    on = np.zeros((n, 6), dtype=bool)
    for a in range(3):
        on[:, 2 * a] = x[:, a] == 0.0
        on[:, 2 * a + 1] = x[:, a] == box[a]

    if tessellation == "qhull":
        offsets, vids, V, owner, bface, normals = _qhull_polygons(x, box, on)
    else:
        offsets, vids, V, owner, bface, normals = _voro_polygons(x, box)

    # 4. drop polygons clipped away or of zero area; order facets by body pair
    area, centroid = _polyhedra.polygon_properties(offsets, vids, V, normals)
    good = (np.diff(offsets) >= 3) & (area > _AREA_TOL) & (bface != _GHOST)
    is_int = bface == -1
    order = np.concatenate([
        np.flatnonzero(good & is_int)[np.lexsort((owner[good & is_int, 1],
                                                  owner[good & is_int, 0]))],
        np.flatnonzero(good & ~is_int)[np.lexsort((bface[good & ~is_int],
                                                   owner[good & ~is_int, 0]))],
    ])
    counts = np.diff(offsets)[order]
    new_off = np.zeros(order.size + 1, dtype=np.int64)
    np.cumsum(counts, out=new_off[1:])
    take = np.repeat(offsets[order], counts) + (np.arange(new_off[-1]) -
                                                np.repeat(new_off[:-1], counts))
    vids, offsets = vids[take], new_off
    owner, bface, normals = owner[order], bface[order], normals[order]
    area, centroid = area[order], centroid[order]
    m = int(np.count_nonzero(bface == -1))

    # compact the vertex array to the vertices in use (what np.unique(vids, return_inverse=True)
    # gives, without its sort)
    mark = np.zeros(V.shape[0], dtype=bool)
    mark[vids] = True
    rank = np.cumsum(mark) - 1
    vids = rank[vids]
    V = V[mark]

    # 5. mass: tetrahedra over all faces of each cell (both owners of an internal facet)
    cell_of, poly_of = [owner[:, 0]], [np.arange(owner.shape[0])]
    sel = owner[:, 1] >= 0
    cell_of.append(owner[sel, 1])
    poly_of.append(np.flatnonzero(sel))
    cell_of = np.concatenate(cell_of)
    poly_of = np.concatenate(poly_of)
    sign = np.concatenate([np.ones(owner.shape[0], np.int64), -np.ones(sel.sum(), np.int64)])
    srt = np.lexsort((poly_of, cell_of))
    cell_of, poly_of, sign = cell_of[srt], poly_of[srt], sign[srt]
    cell_off = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(cell_of, minlength=n), out=cell_off[1:])
    # expand the (cell, polygon) incidences into vertex entries for the tetrahedra
    pc = np.diff(offsets)[poly_of]
    ent_off = np.zeros(poly_of.size + 1, dtype=np.int64)
    np.cumsum(pc, out=ent_off[1:])
    take = np.repeat(offsets[poly_of], pc) + (np.arange(ent_off[-1]) -
                                              np.repeat(ent_off[:-1], pc))
    vol, first, second = _polyhedra.tetra_moments(cell_of, ent_off, vids[take], V,
                                                  centroid[poly_of], x, n)
    mass = _polyhedra.mass_matrices(vol * scale**3, first * scale**4, second * scale**5,
                                    density)

    # facet frames (rows n, l, m)
    fb = owner[:m]
    dvec = x[fb[:, 1]] - x[fb[:, 0]]
    length = np.linalg.norm(dvec, axis=1)
    nvec = dvec / length[:, None]
    lvec, mvec = _polyhedra.plane_basis(nvec)
    frame = np.stack([nvec, lvec, mvec], axis=1)

    boundaries = {FACE_NAMES[f]: np.unique(owner[bface == f, 0]) for f in range(6)}
    on_face = {FACE_NAMES[f]: np.flatnonzero(on[:, f]) for f in range(6)}
    V_si = V * scale
    cells = {
        "vertices": V_si,
        "face_offsets": offsets,
        "face_vertices": vids,
        "face_cells": owner,
        "face_boundary": bface,
        "cell_offsets": cell_off,
        "cell_faces": poly_of,
        "cell_face_sign": sign,
    }
    return Mesostructure(
        size=box * scale,
        nuclei=x * scale,
        volume=vol * scale**3,
        mass=mass,
        density=float(density),
        facet_bodies=fb.copy(),
        facet_area=area[:m] * scale**2,
        facet_centroid=centroid[:m] * scale,
        facet_frame=frame,
        facet_length=length * scale,
        facet_vertex_offsets=offsets[: m + 1].copy(),
        facet_vertices=V_si[vids[: offsets[m]]],
        boundaries=boundaries,
        on_face=on_face,
        cells=cells,
    )


def _voro_polygons(x, box):
    """Steps 1-3 with voro++ (``multivoro``): polygons of all cells, sorted counter-clockwise.

    voro++ computes each cell on its own: the box, cut by the bisector planes of the nearby
    nuclei in order of distance until no farther nucleus can cut it. A nucleus on a face lies
    on the container wall, and its cell is cut there exactly as the face cuts it. The copies of
    a vertex in the cells around it are merged (``_polyhedra.cell_polygons``); the vertices
    within ``_PLANE_TOL`` of a box plane are put on it.

    Returns [offsets, vids, V, owner, bface, normals] like ``_qhull_polygons``.
    """
    import multivoro

    n = x.shape[0]
    blocks, upper = _voro_container(box, n)
    result = multivoro.compute_voronoi(np.ascontiguousarray(x), limits=np.stack([np.zeros(3),
                                                                                 upper]),
                                       radii=np.zeros(n), blocks=blocks)
    verts = [c.get_vertices() for c in result]
    faces = [c.get_face_vertices() for c in result]
    neigh = [c.get_neighbors() for c in result]

    def bases(parts):
        out = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.fromiter(map(len, parts), dtype=np.int64, count=n), out=out[1:])
        return out

    vbase, fbase, nbase = bases(verts), bases(faces), bases(neigh)
    if np.any(np.diff(vbase) < 4):
        raise RuntimeError("voro++ returned an empty cell (internal error)")
    V = np.concatenate(verts)
    fv = np.concatenate(faces)
    nb = np.concatenate(neigh)
    del result, verts, faces, neigh  # (the copies above are all that is used)
    offsets, vids, owner, bface = _polyhedra.cell_polygons(V, vbase, fv, fbase, nb, nbase,
                                                           _PLANE_TOL)
    tol = _PLANE_TOL
    for a in range(3):
        V[np.abs(V[:, a]) <= tol, a] = 0.0
        V[np.abs(V[:, a] - box[a]) <= tol, a] = box[a]
    normals = np.empty((owner.shape[0], 3))
    internal = bface == -1
    d = x[owner[internal, 1]] - x[owner[internal, 0]]
    normals[internal] = d / np.linalg.norm(d, axis=1)[:, None]
    normals[~internal] = _AXIS_NORMAL[bface[~internal]]
    vids = _polyhedra.sort_by_angle(offsets, vids, normals, V)
    return offsets, vids, V, owner, bface, normals


def _voro_container(box, n):
    """Blocks (about one nucleus each) and upper corner of the voro++ container.

    voro++ files a point into block ``int(x * nx / u)`` and leaves one that falls outside the
    blocks without a cell: a nucleus on an upper face (x = box) would get none in a container
    that ends at the box. The container ends the fewest ulps above the box that put such a
    nucleus into the last block (by either rounding of the block width); the wall vertices,
    that far off the face, are put back on it with the others within ``_PLANE_TOL``.
    """
    per = (n / float(np.prod(box))) ** (1.0 / 3.0)
    blocks = np.maximum(1, np.round(per * box)).astype(np.uint32)
    upper = np.array(box, dtype=float)
    for a in range(3):
        nx = float(blocks[a])
        while True:
            upper[a] = np.nextafter(upper[a], np.inf)
            if box[a] * (nx / upper[a]) < nx and box[a] * (1.0 / (upper[a] / nx)) < nx:
                break
    return blocks, upper


def _qhull_polygons(x, box, on):
    """Steps 1-3 with Qhull: polygons of all cells, counter-clockwise, clipped, with caps.

    Returns [offsets, vids, V, owner, bface, normals] (ghost ridges included, bface _GHOST).
    """
    n = x.shape[0]
    # 1. mirrors across the six faces (not of the nuclei on that face)
    parts, parent, face_of = [x], [np.arange(n)], [np.full(n, -1)]
    for f in range(6):
        a, side = divmod(f, 2)
        idx = np.flatnonzero(~on[:, f])
        y = x[idx].copy()
        y[:, a] = 2.0 * (box[a] if side else 0.0) - y[:, a]
        parts.append(y)
        parent.append(idx)
        face_of.append(np.full(idx.size, f))
    aug = np.vstack(parts)
    parent = np.concatenate(parent)
    face_of = np.concatenate(face_of)

    # 2.-3. Voronoi ridges, clipping and caps, tile by tile (Qhull's cost grows faster than
    # linearly on these flat specimens; tiles of ~10^4 points keep it linear)
    pieces = []
    nv = 0
    extent = (aug[:, :2].min(axis=0), aug[:, :2].max(axis=0))  # of every point, all tiles
    for core, window in _tiles(x, aug, box):
        piece = _tile_polygons(x, aug, parent, face_of, on, box, core, window, extent)
        piece[1] += nv  # vertex ids into the concatenated vertex array
        nv += piece[2].shape[0]
        pieces.append(piece)
    offsets = np.zeros(1 + sum(pc[0].size - 1 for pc in pieces), dtype=np.int64)
    np.cumsum(np.concatenate([np.diff(pc[0]) for pc in pieces]), out=offsets[1:])
    vids = np.concatenate([pc[1] for pc in pieces])
    V = np.vstack([pc[2] for pc in pieces])
    owner = np.vstack([pc[3] for pc in pieces])
    bface = np.concatenate([pc[4] for pc in pieces])
    normals = np.vstack([pc[5] for pc in pieces])
    return offsets, vids, V, owner, bface, normals


def _tiles(x, aug, box):
    """Yield (core, window): originals whose cells a tile computes, and its window in (x1, x2).

    The window is the core rectangle grown by a margin; ``_tile_polygons`` checks that it was
    wide enough and grows it otherwise.
    """
    # count only the mirrored points a window can hold: the mirrors across the x1 and x2
    # faces of nuclei far from those faces never enter any window
    m = _TILE_MARGIN
    relevant = np.count_nonzero((aug[:, 0] >= -m) & (aug[:, 0] <= box[0] + m) &
                                (aug[:, 1] >= -m) & (aug[:, 1] <= box[1] + m))
    n_tiles = max(1, int(math.ceil(relevant / _TILE_POINTS)))
    tx = max(1, min(n_tiles, int(round(math.sqrt(n_tiles * box[0] / box[1])))))
    ty = max(1, int(math.ceil(n_tiles / tx)))
    ix = np.minimum((x[:, 0] / (box[0] / tx)).astype(np.int64), tx - 1)
    iy = np.minimum((x[:, 1] / (box[1] / ty)).astype(np.int64), ty - 1)
    for i in range(tx):
        for j in range(ty):
            core = (ix == i) & (iy == j)
            if not core.any():
                continue
            rect = np.array([i * box[0] / tx, (i + 1) * box[0] / tx,
                             j * box[1] / ty, (j + 1) * box[1] / ty])
            yield core, rect


def _tile_polygons(x, aug, parent, face_of, on, box, core, rect, extent):
    """Polygons of the cells of the ``core`` nuclei, clipped to the box, with caps.

    Returns [offsets, vids, V, owner, bface, normals] (owner in global nucleus indices): the
    internal facets whose lower body is in the core, and the boundary faces of core cells.
    Raises RuntimeError if no window up to 64 l_min proves the core cells exact.
    """
    tol = _PLANE_TOL
    margin = _TILE_MARGIN
    lo_all, hi_all = extent
    while True:
        win = np.array([rect[0] - margin, rect[1] + margin, rect[2] - margin, rect[3] + margin])
        W = np.flatnonzero((aug[:, 0] >= win[0]) & (aug[:, 0] <= win[1]) &
                           (aug[:, 1] >= win[2]) & (aug[:, 1] <= win[3]))
        result = _window_polygons(x, aug, parent, face_of, on, box, core, W, win,
                                  lo_all, hi_all, tol)
        if result is not None:
            return result
        margin *= 2.0
        if margin > 64.0:
            raise RuntimeError("Voronoi tile window did not converge (internal error)")


def _window_polygons(x, aug, parent, face_of, on, box, core, W, win, lo_all, hi_all, tol):
    """One tile: Voronoi of the window points ``W``; None when the window is too small."""
    n = x.shape[0]
    vor = Voronoi(aug[W])
    V = vor.vertices.copy()
    rp = W[vor.ridge_points]
    p, q = rp[:, 0], rp[:, 1]
    po, qo = p < n, q < n
    internal = po & qo
    bnd_pq = po & ~qo & (parent[q] == p)
    bnd_qp = qo & ~po & (parent[p] == q)
    # Ridges between a nucleus on a face and another nucleus's mirror bound the part of its
    # cell outside the box; they are needed to cut that cell exactly, then dropped ("ghosts").
    on_any = on.any(axis=1)
    ghost_pq = po & ~qo & ~bnd_pq & on_any[np.minimum(p, n - 1)]
    ghost_qp = qo & ~po & ~bnd_qp & on_any[np.minimum(q, n - 1)]
    core_p = po & core[np.minimum(p, n - 1)]
    core_q = qo & core[np.minimum(q, n - 1)]
    keep = (internal & (core_p | core_q)) | ((bnd_pq | ghost_pq) & core_p) | \
        ((bnd_qp | ghost_qp) & core_q)
    rv = vor.ridge_vertices
    lens = np.fromiter(map(len, rv), dtype=np.int64, count=len(rv))
    flat = np.fromiter(itertools.chain.from_iterable(rv), dtype=np.int64, count=int(lens.sum()))
    off_all = np.zeros(lens.size + 1, dtype=np.int64)
    np.cumsum(lens, out=off_all[1:])
    kidx = np.flatnonzero(keep)
    klens = lens[kidx]
    offsets = np.zeros(kidx.size + 1, dtype=np.int64)
    np.cumsum(klens, out=offsets[1:])
    take = np.repeat(off_all[kidx], klens) + (np.arange(offsets[-1]) -
                                              np.repeat(offsets[:-1], klens))
    vids = flat[take]
    if np.any(vids < 0):
        return None  # a core cell is open in this window: grow it
    kp, kq = p[kidx], q[kidx]
    kint = internal[kidx]
    owner = np.full((kidx.size, 2), -1, dtype=np.int64)
    owner[kint, 0] = np.minimum(kp[kint], kq[kint])
    owner[kint, 1] = np.maximum(kp[kint], kq[kint])
    orig = np.where(kp < n, kp, kq)
    other = np.where(kp < n, kq, kp)
    owner[~kint, 0] = orig[~kint]
    bface = np.full(kidx.size, -1, dtype=np.int64)
    kb = (bnd_pq | bnd_qp)[kidx]
    bface[kb] = face_of[other[kb]]
    kg = (ghost_pq | ghost_qp)[kidx]
    bface[kg] = _GHOST

    axis_normal = _AXIS_NORMAL
    normals = np.empty((kidx.size, 3))
    d = aug[other] - aug[orig]
    d[kint] = x[owner[kint, 1]] - x[owner[kint, 0]]  # facet normal points from i to j > i
    normals[:] = d / np.linalg.norm(d, axis=1)[:, None]
    normals[kb] = axis_normal[bface[kb]]
    # security radius: a vertex is a true Voronoi vertex when its nucleus is nearer than any
    # point outside the window can be
    pid = _polyhedra.polygon_index(offsets)
    cc = np.where(kint, np.where(core[np.maximum(owner[:, 0], 0)], owner[:, 0], owner[:, 1]),
                  owner[:, 0])[pid]
    Vv = V[vids]
    dv = np.linalg.norm(Vv - x[cc], axis=1)
    bd = np.full(dv.size, np.inf)
    if win[0] > lo_all[0]:
        bd = np.minimum(bd, Vv[:, 0] - win[0])
    if win[1] < hi_all[0]:
        bd = np.minimum(bd, win[1] - Vv[:, 0])
    if win[2] > lo_all[1]:
        bd = np.minimum(bd, Vv[:, 1] - win[2])
    if win[3] < hi_all[1]:
        bd = np.minimum(bd, win[3] - Vv[:, 1])
    if np.any(dv >= bd - 1e-9):
        return None
    for a in range(3):
        V[np.abs(V[:, a]) <= tol, a] = 0.0
        V[np.abs(V[:, a] - box[a]) <= tol, a] = box[a]
    vids = _polyhedra.sort_by_angle(offsets, vids, normals, V)

    # 3. clip every polygon by the six planes; caps for the cells of nuclei on each face
    for f in range(6):
        a, side = divmod(f, 2)
        value = box[a] if side else 0.0
        offsets, vids, V = _polyhedra.clip_by_plane(offsets, vids, V, a, value,
                                                    1.0 if side else -1.0, tol)
        on_f = on[:, f] & core
        if not on_f.any():
            continue
        pid = _polyhedra.polygon_index(offsets)
        on_plane = V[vids, a] == value
        cells_e, vids_e = [], []
        for col in (0, 1):
            own = owner[pid, col]
            sel = on_plane & (own >= 0)
            sel[sel] = on_f[own[sel]]
            cells_e.append(own[sel])
            vids_e.append(vids[sel])
        key = np.unique(np.concatenate(cells_e) * V.shape[0] + np.concatenate(vids_e))
        cap_cell, cap_vid = key // V.shape[0], key % V.shape[0]
        cells_u, counts = np.unique(cap_cell, return_counts=True)
        if cells_u.size != on_f.sum() or counts.min() < 3:
            raise RuntimeError(f"degenerate cut of the cells on face {FACE_NAMES[f]} "
                               "(internal error)")
        cap_off = np.zeros(cells_u.size + 1, dtype=np.int64)
        np.cumsum(counts, out=cap_off[1:])
        cap_normals = np.repeat(axis_normal[f][None, :], cells_u.size, axis=0)
        cap_vid = _polyhedra.sort_by_angle(cap_off, cap_vid, cap_normals, V)
        offsets = np.concatenate([offsets, offsets[-1] + cap_off[1:]])
        vids = np.concatenate([vids, cap_vid])
        owner = np.vstack([owner, np.stack([cells_u, np.full(cells_u.size, -1)], axis=1)])
        bface = np.concatenate([bface, np.full(cells_u.size, f)])
        normals = np.vstack([normals, cap_normals])

    keep = np.where(bface == -1, core[np.maximum(owner[:, 0], 0)],
                    (bface >= 0) & core[np.maximum(owner[:, 0], 0)])
    counts = np.diff(offsets)[keep]
    new_off = np.zeros(counts.size + 1, dtype=np.int64)
    np.cumsum(counts, out=new_off[1:])
    take = np.repeat(offsets[:-1][keep], counts) + (np.arange(new_off[-1]) -
                                                    np.repeat(new_off[:-1], counts))
    return [new_off, vids[take], V, owner[keep], bface[keep], normals[keep]]
