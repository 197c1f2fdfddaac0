"""Vectorised operations on ragged sets of convex planar polygons (Voronoi facets and faces).

A polygon set is ``(offsets, vids)``: polygon p has the vertex ids
``vids[offsets[p]:offsets[p+1]]`` into a shared vertex array ``V`` (P, 3). Everything here works
on all polygons at once, with numpy or in a numba kernel; there is no Python loop over polygons
or cells.
"""

from __future__ import annotations

import numba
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
    Returns the reordered ``vids``; ``offsets`` are unchanged. The first vertex is the one of
    least angle in (-pi, pi] from u (``plane_basis``); ties keep their order.
    """
    if vids.size == 0:
        return vids
    u, w = plane_basis(normals)
    return _sort_by_angle(offsets, vids, V, u, w)


@numba.njit(cache=True)
def _vertex_mean(vids, V, s, e):
    """Mean of the vertices ``vids[s:e]`` as a running sum over them, then one division per
    coordinate (by 1 for an empty polygon, whose mean is then 0)."""
    m0 = 0.0
    m1 = 0.0
    m2 = 0.0
    for q in range(s, e):
        v = vids[q]
        m0 += V[v, 0]
        m1 += V[v, 1]
        m2 += V[v, 2]
    cnt = float(max(e - s, 1))
    return m0 / cnt, m1 / cnt, m2 / cnt


@numba.njit(cache=True)
def _sort_by_angle(offsets, vids, V, u, w):
    # The arithmetic is that of the numpy formulation this replaced, operation for operation
    # (the vertex mean as a running sum, dot products summed as ((0 + x0) + x2) + x1 like
    # numpy's einsum), so that the order is the same bit for bit.
    out = np.empty_like(vids)
    nf = offsets.size - 1
    for p in range(nf):
        s, e = offsets[p], offsets[p + 1]
        if e <= s:
            continue
        m0, m1, m2 = _vertex_mean(vids, V, s, e)
        ang = np.empty(e - s)
        for q in range(s, e):
            v = vids[q]
            d0 = V[v, 0] - m0
            d1 = V[v, 1] - m1
            d2 = V[v, 2] - m2
            # from +0.0, as einsum: the sign of a zero decides atan2 = +-pi
            y = ((0.0 + d0 * w[p, 0]) + d2 * w[p, 2]) + d1 * w[p, 1]
            x = ((0.0 + d0 * u[p, 0]) + d2 * u[p, 2]) + d1 * u[p, 1]
            ang[q - s] = np.arctan2(y, x)
        order = np.argsort(ang, kind="mergesort")
        for r in range(e - s):
            out[s + r] = vids[s + order[r]]
    return out


def polygon_properties(offsets: np.ndarray, vids: np.ndarray, V: np.ndarray,
                       normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Area and area centroid of ordered planar polygons.

    Fan triangulation from the vertex mean; the triangle areas are signed along ``normals``
    so that the result is exact for any ordered convex polygon.

    Returns
    -------
    area : (F,) float
    centroid : (F, 3) float
        NaN for a polygon of zero area.
    """
    return _polygon_properties(offsets, vids, V, normals)


@numba.njit(cache=True)
def _polygon_properties(offsets, vids, V, normals):
    # operation for operation the numpy formulation this replaced (see _sort_by_angle)
    nf = offsets.size - 1
    area = np.zeros(nf)
    centroid = np.zeros((nf, 3))
    for p in range(nf):
        s, e = offsets[p], offsets[p + 1]
        m0, m1, m2 = _vertex_mean(vids, V, s, e)
        A = 0.0
        c0 = 0.0
        c1 = 0.0
        c2 = 0.0
        n0, n1, n2 = normals[p, 0], normals[p, 1], normals[p, 2]
        for q in range(s, e):
            v = vids[q]
            t = vids[q + 1] if q + 1 < e else vids[s]
            a0 = V[v, 0] - m0
            a1 = V[v, 1] - m1
            a2 = V[v, 2] - m2
            b0 = V[t, 0] - m0
            b1 = V[t, 1] - m1
            b2 = V[t, 2] - m2
            x0 = a1 * b2 - a2 * b1
            x1 = a2 * b0 - a0 * b2
            x2 = a0 * b1 - a1 * b0
            tri = 0.5 * (((0.0 + x0 * n0) + x2 * n2) + x1 * n1)
            A += tri
            c0 += tri * (m0 + (a0 + b0) / 3.0)
            c1 += tri * (m1 + (a1 + b1) / 3.0)
            c2 += tri * (m2 + (a2 + b2) / 3.0)
        area[p] = A
        if A != 0.0:
            centroid[p, 0] = c0 / A
            centroid[p, 1] = c1 / A
            centroid[p, 2] = c2 / A
        else:
            centroid[p, 0] = np.nan
            centroid[p, 1] = np.nan
            centroid[p, 2] = np.nan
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

    The sums run over the vertex entries in order, in blocks of ``chunk`` entries whose
    per-cell sums are then added up (the order of the numpy formulation this replaced, so the
    values are the same bit for bit).

    Returns
    -------
    vol : (n,) float
    first : (n, 3) float
        Static moment  int r dV.
    second : (n, 3, 3) float
        Covariance  int r r^T dV.
    """
    return _tetra_moments(cell, offsets, vids, V, centroid, nuclei, n_cells, chunk)


@numba.njit(cache=True)
def _tetra_moments(cell, offsets, vids, V, centroid, nuclei, n_cells, chunk):
    acc = np.zeros((n_cells, 10))  # vol, first (3), second (a <= b: 6)
    part = np.zeros((n_cells, 10))
    touched = np.empty(n_cells, np.int64)
    seen = np.zeros(n_cells, np.bool_)
    total = offsets[-1]
    p = 0
    for s0 in range(0, total, chunk):
        s1 = min(s0 + chunk, total)
        nt = 0
        for k in range(s0, s1):
            while offsets[p + 1] <= k:
                p += 1
            c = cell[p]
            if not seen[c]:
                seen[c] = True
                touched[nt] = c
                nt += 1
            t = k + 1 if k + 1 < offsets[p + 1] else offsets[p]
            x0, x1, x2 = nuclei[c, 0], nuclei[c, 1], nuclei[c, 2]
            r2 = (centroid[p, 0] - x0, centroid[p, 1] - x1, centroid[p, 2] - x2)
            va = vids[k]
            vb = vids[t]
            r3 = (V[va, 0] - x0, V[va, 1] - x1, V[va, 2] - x2)
            r4 = (V[vb, 0] - x0, V[vb, 1] - x1, V[vb, 2] - x2)
            y0 = r3[1] * r4[2] - r3[2] * r4[1]
            y1 = r3[2] * r4[0] - r3[0] * r4[2]
            y2 = r3[0] * r4[1] - r3[1] * r4[0]
            vt = abs(((0.0 + r2[0] * y0) + r2[2] * y2) + r2[1] * y1) / 6.0
            rs = ((r2[0] + r3[0]) + r4[0], (r2[1] + r3[1]) + r4[1], (r2[2] + r3[2]) + r4[2])
            part[c, 0] += vt
            for a in range(3):
                part[c, 1 + a] += vt * rs[a] / 4.0
            col = 4
            for a in range(3):
                for b in range(a, 3):
                    q = ((r2[a] * r2[b] + r3[a] * r3[b]) + r4[a] * r4[b]) + rs[a] * rs[b]
                    part[c, col] += vt * q / 20.0
                    col += 1
        for i in range(nt):
            c = touched[i]
            for col in range(10):
                acc[c, col] += part[c, col]
                part[c, col] = 0.0
            seen[c] = False
    vol = acc[:, 0].copy()
    first = acc[:, 1:4].copy()
    second = np.empty((n_cells, 3, 3))
    col = 4
    for a in range(3):
        for b in range(a, 3):
            for c in range(n_cells):
                second[c, a, b] = acc[c, col]
                second[c, b, a] = acc[c, col]
            col += 1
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


@numba.njit(cache=True)
def _root(parent, a):
    """Root of ``a`` in the union-find forest ``parent``, with path compression."""
    r = a
    while parent[r] != r:
        r = parent[r]
    while parent[a] != r:
        nxt = parent[a]
        parent[a] = r
        a = nxt
    return r


@numba.njit(cache=True)
def cell_polygons(V, vbase, fv, fvb, nb, nbb, tol):
    """Polygons of independently computed convex cells, with the copies of a vertex merged.

    Input: cell c has the vertices ``V[vbase[c]:vbase[c+1]]`` and faces in voro++'s layout:
    ``fv[fvb[c]:fvb[c+1]]`` is ``[k, v_1 .. v_k, k', ...]`` (local vertex ids), the face's
    neighbour is ``nb[nbb[c] + f]`` (a cell id, or -1 .. -6 for the walls x1_min .. x3_max).

    Each cell lists its copy of a shared vertex. The copies are matched across the two
    polygons of every facet (nearest vertex within ``tol``) and merged in a union-find whose
    root is the lowest copy, so every vertex gets the coordinates of the first cell that has it
    and cells that meet only at an edge or a vertex are joined through the face-neighbours
    around it.

    Returns
    -------
    offsets, vids : the polygons in cell and face order (vertex ids are the merged copies'
        ids into ``V``): each internal facet once, from its lower cell (from the upper one
        when only that one has it), and every wall face of every cell.
    owner : (F, 2) int
        (i, j), i < j, for a facet; (c, -1) for a wall face.
    bface : (F,) int
        -1 for a facet, else the wall index 0 .. 5.
    """
    n = vbase.size - 1
    nf = nb.size
    fstart = np.empty(nf, np.int64)
    flen = np.empty(nf, np.int64)
    fcell = np.empty(nf, np.int64)
    for c in range(n):
        p = fvb[c]
        for g in range(nbb[c], nbb[c + 1]):
            k = fv[p]
            fstart[g] = p + 1
            flen[g] = k
            fcell[g] = c
            p += k + 1
    parent = np.arange(V.shape[0])
    tol2 = tol * tol
    emit = np.zeros(nf, np.int8)  # 1: facet taken from this cell, 2: wall face
    for g in range(nf):
        c = fcell[g]
        j = nb[g]
        if j < 0:
            emit[g] = 2
            continue
        h = -1  # the facet's polygon in the other cell
        for q in range(nbb[j], nbb[j + 1]):
            if nb[q] == c:
                h = q
                break
        if j > c or h < 0:
            emit[g] = 1
        if j > c and h >= 0:
            for s in range(flen[h]):
                b = vbase[j] + fv[fstart[h] + s]
                best = -1
                bd = tol2
                for r in range(flen[g]):
                    a = vbase[c] + fv[fstart[g] + r]
                    d = 0.0
                    for ax in range(3):
                        t = V[a, ax] - V[b, ax]
                        d += t * t
                    if d <= bd:
                        bd = d
                        best = a
                if best >= 0:
                    ra = _root(parent, best)
                    rb = _root(parent, b)
                    if ra < rb:
                        parent[rb] = ra
                    elif rb < ra:
                        parent[ra] = rb
    m = 0
    total = 0
    for g in range(nf):
        if emit[g]:
            m += 1
            total += flen[g]
    offsets = np.zeros(m + 1, np.int64)
    vids = np.empty(total, np.int64)
    owner = np.full((m, 2), -1, np.int64)
    bface = np.full(m, -1, np.int64)
    k = 0
    e = 0
    for g in range(nf):
        if not emit[g]:
            continue
        c = fcell[g]
        j = nb[g]
        if emit[g] == 2:
            owner[k, 0] = c
            bface[k] = -j - 1
        else:
            owner[k, 0] = min(c, j)
            owner[k, 1] = max(c, j)
        for s in range(flen[g]):
            vids[e] = _root(parent, vbase[c] + fv[fstart[g] + s])
            e += 1
        k += 1
        offsets[k] = e
    return offsets, vids, owner, bface
