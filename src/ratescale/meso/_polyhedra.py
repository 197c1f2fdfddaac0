"""Vectorised operations on ragged sets of convex planar polygons (Voronoi facets and faces).

A polygon set is ``(offsets, vids)``: polygon p has the vertex ids
``vids[offsets[p]:offsets[p+1]]`` into a shared vertex array ``V`` (P, 3). Everything here works
on all polygons at once with numpy; there is no Python loop over polygons or cells.
"""

from __future__ import annotations

import numpy as np


def polygon_index(offsets: np.ndarray) -> np.ndarray:
    """Polygon id of each vertex entry, (K,) int."""
    return np.repeat(np.arange(offsets.size - 1), np.diff(offsets))


def next_entry(offsets: np.ndarray) -> np.ndarray:
    """Index of the cyclically next vertex entry within the same polygon, (K,) int."""
    k = int(offsets[-1])
    nxt = np.arange(1, k + 1)
    ends = offsets[1:] - 1
    nonempty = np.diff(offsets) > 0
    nxt[ends[nonempty]] = offsets[:-1][nonempty]
    return nxt


def plane_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (u, w) with u x w = n for each unit normal n, both (F, 3).

    u is n x e, with e the coordinate axis least aligned with n, so the basis is well
    conditioned and depends on n only (a deterministic facet frame).
    """
    k = np.argmin(np.abs(normals), axis=1)
    e = np.zeros_like(normals)
    e[np.arange(normals.shape[0]), k] = 1.0
    u = np.cross(normals, e)
    u /= np.linalg.norm(u, axis=1)[:, None]
    w = np.cross(normals, u)
    return u, w


def sort_by_angle(offsets: np.ndarray, vids: np.ndarray, normals: np.ndarray,
                  V: np.ndarray) -> np.ndarray:
    """Reorder each polygon's vertices counter-clockwise about its normal.

    Valid for convex polygons (the angle is taken about the vertex mean, an interior point).
    Returns the reordered ``vids``; ``offsets`` are unchanged.
    """
    if vids.size == 0:
        return vids
    pid = polygon_index(offsets)
    counts = np.diff(offsets)
    mean = np.zeros((counts.size, 3))
    for a in range(3):
        mean[:, a] = np.bincount(pid, V[vids, a], minlength=counts.size)
    mean /= np.maximum(counts, 1)[:, None]
    u, w = plane_basis(normals)
    d = V[vids] - mean[pid]
    ang = np.arctan2(np.einsum("ij,ij->i", d, w[pid]), np.einsum("ij,ij->i", d, u[pid]))
    order = np.lexsort((ang, pid))
    return vids[order]


def polygon_properties(offsets: np.ndarray, vids: np.ndarray, V: np.ndarray,
                       normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Area and area centroid of ordered planar polygons.

    Fan triangulation from the vertex mean; the triangle areas are signed along ``normals``
    so that the result is exact for any ordered convex polygon.

    Returns
    -------
    area : (F,) float
    centroid : (F, 3) float
    """
    nf = offsets.size - 1
    pid = polygon_index(offsets)
    counts = np.maximum(np.diff(offsets), 1)
    mean = np.zeros((nf, 3))
    for a in range(3):
        mean[:, a] = np.bincount(pid, V[vids, a], minlength=nf)
    mean /= counts[:, None]
    nxt = next_entry(offsets)
    a_ = V[vids] - mean[pid]
    b_ = V[vids[nxt]] - mean[pid]
    tri = 0.5 * np.einsum("ij,ij->i", np.cross(a_, b_), normals[pid])
    area = np.bincount(pid, tri, minlength=nf)
    centroid = np.zeros((nf, 3))
    tri_c = mean[pid] + (a_ + b_) / 3.0
    for a in range(3):
        centroid[:, a] = np.bincount(pid, tri * tri_c[:, a], minlength=nf)
    with np.errstate(invalid="ignore", divide="ignore"):
        centroid /= area[:, None]
    return area, centroid


def clip_by_plane(offsets, vids, V, axis, value, outward, tol):
    """Clip polygons to the half-space ``outward * (x[axis] - value) <= 0``.

    Sutherland–Hodgman on every polygon at once. Vertices within ``tol`` of the plane are
    snapped onto it (in ``V``, shared by all polygons) and count as inside, so a polygon that
    only touches the plane is left alone and no duplicate points arise. The intersection point
    of an edge is computed once per edge from its lower vertex id, so polygons that share the
    edge share the new vertex (id and bits).

    Returns
    -------
    offsets, vids, V : the clipped set (polygons may end with fewer than 3 vertices) and the
        vertex array with the new intersection points appended.
    """
    x = V[:, axis]
    near = np.abs(x - value) <= tol
    V[near, axis] = value
    s = outward * (V[:, axis] - value)
    s_e = s[vids]
    out_e = s_e > tol
    if not out_e.any():
        return offsets, vids, V
    in_e = s_e < -tol
    nxt = next_entry(offsets)
    vb = vids[nxt]
    emit_self = ~out_e
    emit_x = (in_e & out_e[nxt]) | (out_e & in_e[nxt])
    lo = np.minimum(vids[emit_x], vb[emit_x])
    hi = np.maximum(vids[emit_x], vb[emit_x])
    nv = V.shape[0]
    keys, inverse = np.unique(lo.astype(np.int64) * nv + hi, return_inverse=True)
    klo, khi = keys // nv, keys % nv
    t = s[klo] / (s[klo] - s[khi])
    X = V[klo] + t[:, None] * (V[khi] - V[klo])
    X[:, axis] = value
    V = np.vstack([V, X])
    counts = emit_self.astype(np.int64) + emit_x
    end = np.cumsum(counts)
    start = end - counts
    new = np.empty(int(end[-1]) if end.size else 0, dtype=np.int64)
    new[start[emit_self]] = vids[emit_self]
    new[start[emit_x] + emit_self[emit_x]] = nv + inverse
    pid = polygon_index(offsets)
    per_poly = np.bincount(pid, counts, minlength=offsets.size - 1)
    new_off = np.zeros(offsets.size, dtype=np.int64)
    np.cumsum(per_poly, out=new_off[1:])
    return new_off, new, V


def tetra_moments(cell, offsets, vids, V, centroid, nuclei, n_cells, chunk=1 << 19):
    """Volume, first and second moments of cells about their nuclei (density 1).

    Every polygon p owned by ``cell[p]`` is split into tetrahedra (nucleus, area centroid,
    v_a, v_a+1) (spec §5). With r_i the vertices relative to the nucleus,
    V_T = |det(r2, r3, r4)|/6 (r1 = 0), S_T = V_T sum(r)/4 and
    C_T = V_T/20 [sum r r^T + (sum r)(sum r)^T], exact for a tetrahedron.

    Returns
    -------
    vol : (n,) float
    first : (n, 3) float
        Static moment  int r dV.
    second : (n, 3, 3) float
        Covariance  int r r^T dV.
    """
    pid = polygon_index(offsets)
    nxt = next_entry(offsets)
    vol = np.zeros(n_cells)
    first = np.zeros((n_cells, 3))
    second = np.zeros((n_cells, 3, 3))
    for s in range(0, pid.size, chunk):
        e = slice(s, min(s + chunk, pid.size))
        p = pid[e]
        c = cell[p]
        xk = nuclei[c]
        r2 = centroid[p] - xk
        r3 = V[vids[e]] - xk
        r4 = V[vids[nxt[e]]] - xk
        vt = np.abs(np.einsum("ij,ij->i", r2, np.cross(r3, r4))) / 6.0
        rs = r2 + r3 + r4
        vol += np.bincount(c, vt, minlength=n_cells)
        for a in range(3):
            first[:, a] += np.bincount(c, vt * rs[:, a] / 4.0, minlength=n_cells)
        for a in range(3):
            for b in range(a, 3):
                q = (r2[:, a] * r2[:, b] + r3[:, a] * r3[:, b] + r4[:, a] * r4[:, b]
                     + rs[:, a] * rs[:, b])
                second[:, a, b] += np.bincount(c, vt * q / 20.0, minlength=n_cells)
    for a in range(3):
        for b in range(a):
            second[:, a, b] = second[:, b, a]
    return vol, first, second


def mass_matrices(vol, first, second, density):
    """6x6 rigid-body mass matrices about the nuclei (spec §5), (n, 6, 6).

    [[m I, -[S]x], [[S]x, J]] with m = rho V, S = rho int r, J = tr(C) I - C, C = rho int r r^T.
    """
    n = vol.size
    m = density * vol
    S = density * first
    C = density * second
    J = np.trace(C, axis1=1, axis2=2)[:, None, None] * np.eye(3) - C
    Sx = np.zeros((n, 3, 3))
    Sx[:, 0, 1], Sx[:, 0, 2] = -S[:, 2], S[:, 1]
    Sx[:, 1, 0], Sx[:, 1, 2] = S[:, 2], -S[:, 0]
    Sx[:, 2, 0], Sx[:, 2, 1] = -S[:, 1], S[:, 0]
    M = np.zeros((n, 6, 6))
    M[:, :3, :3] = m[:, None, None] * np.eye(3)
    M[:, :3, 3:] = -Sx
    M[:, 3:, :3] = Sx
    M[:, 3:, 3:] = J
    return M
