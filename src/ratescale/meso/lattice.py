"""A regular cubic lattice of rigid bodies: an analytic test geometry for the discrete solver.

Nuclei sit on a grid ``x = (i·a, j·a, k·a)`` that includes the specimen faces (like spec §9
resolution 1), so the specimen is ``[0, (n1-1)a] × [0, (n2-1)a] × [0, (n3-1)a]`` and the cells of
face nuclei are boxes cut by the face (half or quarter cubes). Every quantity is exact: box
volumes, box mass matrices about the (off-centre) nucleus, square facets between grid neighbours.
With normal and shear facet springs this lattice has Poisson ratio 0 and Young's modulus E0 along
the axes, which makes it a good oracle for kinematics, assembly and wave-speed tests.
"""

from __future__ import annotations

import numpy as np

from ratescale.errors import InputError
from ratescale.meso.structure import FACE_NAMES, Mesostructure


def box_mass_matrix(lo: np.ndarray, hi: np.ndarray, nucleus: np.ndarray, density: float) -> np.ndarray:
    """Rigid-body mass matrices of boxes about given reference points.

    Parameters
    ----------
    lo, hi : (n, 3) float
        Box corners [m].
    nucleus : (n, 3) float
        Reference points (DOF location) [m].
    density : float
        [kg/m^3].

    Returns
    -------
    (n, 6, 6) float
        ``[[m I, -[S]x], [[S]x, J]]`` in DOFs (u, θ) (spec §5).
    """
    ext = hi - lo
    vol = np.prod(ext, axis=1)
    mass = density * vol
    d = 0.5 * (lo + hi) - nucleus
    static = mass[:, None] * d  # first moment S about the nucleus
    second = mass[:, None, None] * (d[:, :, None] * d[:, None, :]
                                    + np.einsum("ni,ij->nij", ext**2 / 12.0, np.eye(3)))
    inertia = np.trace(second, axis1=1, axis2=2)[:, None, None] * np.eye(3) - second
    out = np.zeros((len(vol), 6, 6))
    out[:, :3, :3] = mass[:, None, None] * np.eye(3)
    cross = skew(static)
    out[:, :3, 3:] = -cross
    out[:, 3:, :3] = cross
    out[:, 3:, 3:] = inertia
    return out


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices ``[v]x`` (…, 3, 3) of vectors (…, 3): ``[v]x w = v × w``."""
    z = np.zeros(v.shape[:-1])
    return np.stack([
        np.stack([z, -v[..., 2], v[..., 1]], axis=-1),
        np.stack([v[..., 2], z, -v[..., 0]], axis=-1),
        np.stack([-v[..., 1], v[..., 0], z], axis=-1),
    ], axis=-2)


def cubic_lattice(shape: tuple[int, int, int], spacing: float, density: float = 3260.0) -> Mesostructure:
    """Build a cubic lattice mesostructure.

    Parameters
    ----------
    shape : (3,) int
        Nuclei per axis (n1, n2, n3), each >= 2.
    spacing : float
        Grid spacing a [m]; every facet has length l = a.
    density : float
        [kg/m^3].

    Returns
    -------
    Mesostructure
        Size ``(n-1)·a`` per axis; ``on_face`` and ``boundaries`` both hold the face nuclei.
    """
    shape = tuple(int(s) for s in shape)
    if len(shape) != 3 or min(shape) < 2:
        raise InputError(f"lattice shape {shape!r} must have three entries >= 2")
    if not spacing > 0:
        raise InputError(f"lattice spacing {spacing!r} must be positive [m]")
    a = float(spacing)
    size = np.array([(s - 1) * a for s in shape])
    grid = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), axis=-1).reshape(-1, 3)
    nuclei = grid * a
    index = np.arange(len(grid)).reshape(shape)
    lo = np.clip(nuclei - a / 2, 0.0, size)
    hi = np.clip(nuclei + a / 2, 0.0, size)
    volume = np.prod(hi - lo, axis=1)
    mass = box_mass_matrix(lo, hi, nuclei, density)

    pairs, frames = [], []
    for axis in range(3):
        sl_i = [slice(None)] * 3
        sl_j = [slice(None)] * 3
        sl_i[axis] = slice(0, -1)
        sl_j[axis] = slice(1, None)
        i = index[tuple(sl_i)].ravel()
        j = index[tuple(sl_j)].ravel()
        pairs.append(np.stack([i, j], axis=1))
        eye = np.eye(3)
        frame = np.stack([eye[axis], eye[(axis + 1) % 3], eye[(axis + 2) % 3]])
        frames.append(np.broadcast_to(frame, (len(i), 3, 3)))
    facet_bodies = np.concatenate(pairs)
    facet_frame = np.ascontiguousarray(np.concatenate(frames))
    bi, bj = facet_bodies[:, 0], facet_bodies[:, 1]
    normal = facet_frame[:, 0, :]
    # The shared face: the overlap of the two boxes, flat in the normal direction.
    f_lo = np.maximum(lo[bi], lo[bj])
    f_hi = np.minimum(hi[bi], hi[bj])
    mid = 0.5 * (nuclei[bi] + nuclei[bj])
    f_lo = np.where(normal > 0.5, mid, f_lo)
    f_hi = np.where(normal > 0.5, mid, f_hi)
    ext = f_hi - f_lo
    area = np.prod(np.where(normal > 0.5, 1.0, ext), axis=1)
    centroid = 0.5 * (f_lo + f_hi)
    t1, t2 = facet_frame[:, 1, :], facet_frame[:, 2, :]
    h1 = 0.5 * np.sum(ext * t1, axis=1)[:, None] * t1
    h2 = 0.5 * np.sum(ext * t2, axis=1)[:, None] * t2
    corners = np.stack([centroid - h1 - h2, centroid + h1 - h2, centroid + h1 + h2,
                        centroid - h1 + h2], axis=1)
    m = len(facet_bodies)

    faces = {}
    for axis in range(3):
        faces[FACE_NAMES[2 * axis]] = np.flatnonzero(grid[:, axis] == 0)
        faces[FACE_NAMES[2 * axis + 1]] = np.flatnonzero(grid[:, axis] == shape[axis] - 1)
    return Mesostructure(
        size=size, nuclei=nuclei, volume=volume, mass=mass, density=float(density),
        facet_bodies=facet_bodies, facet_area=area, facet_centroid=centroid,
        facet_frame=facet_frame, facet_length=np.full(m, a),
        facet_vertex_offsets=np.arange(0, 4 * m + 1, 4), facet_vertices=corners.reshape(-1, 3),
        boundaries={k: v.copy() for k, v in faces.items()}, on_face=faces,
        cells={"box_lo": lo, "box_hi": hi},
    )
