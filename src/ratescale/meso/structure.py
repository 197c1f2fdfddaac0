"""The mesostructure of one realization: plain arrays, no behaviour beyond derived views.

This is the contract between ``meso.geometry`` (which builds it), ``meso.fields`` (which reads
facet centroids) and ``discrete`` (which simulates it). SI units.

Conventions
-----------
* Axis x1 is the loading direction (specimen size D), x2 the width (L), x3 the thickness (b);
  the specimen occupies [0, D] x [0, L] x [0, b].
* Facet k joins bodies ``facet_bodies[k] = (i, j)`` with i < j; its frame rows are
  (n, l, m) with n = (x_j - x_i)/|x_j - x_i| pointing from i to j (spec §8.B).
* Mass matrices are 6x6 about the nucleus in the DOF order (u1, u2, u3, θ1, θ2, θ3), with the
  translation–rotation coupling (spec §5).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FACE_NAMES = ("x1_min", "x1_max", "x2_min", "x2_max", "x3_min", "x3_max")


@dataclass(frozen=True)
class Mesostructure:
    """One Voronoi specimen.

    Attributes
    ----------
    size : (3,) float
        Specimen dimensions (D, L, b) [m].
    nuclei : (n, 3) float
        Nucleus (body reference point) positions [m].
    volume : (n,) float
        Cell volumes [m^3].
    mass : (n, 6, 6) float
        Consistent rigid-body mass matrix of each cell about its nucleus [kg, kg m, kg m^2].
    density : float
        Mass density used for ``mass`` [kg/m^3].
    facet_bodies : (m, 2) int
        Body pair of each internal facet, i < j.
    facet_area : (m,) float
        Polygon area [m^2].
    facet_centroid : (m, 3) float
        Area centroid of the polygon [m].
    facet_frame : (m, 3, 3) float
        Rows n, l, m of the orthonormal facet frame.
    facet_length : (m,) float
        Nucleus distance l_ij [m].
    facet_vertex_offsets : (m + 1,) int
        Polygon k has vertices ``facet_vertices[offsets[k]:offsets[k+1]]`` (ordered around it).
    facet_vertices : (K, 3) float
        Concatenated polygon vertices [m].
    boundaries : dict[str, (k,) int]
        Bodies whose cells touch each specimen face, keyed by ``FACE_NAMES``.
    on_face : dict[str, (k,) int]
        Bodies whose *nucleus* lies on each face (spec §9 resolution 1); loads act on these.
    cells : dict[str, np.ndarray]
        Cell polyhedra for output (layout documented in ``meso.geometry``).
    generation : dict
        How the nuclei were placed (``meso.geometry.generate``): ``l_min`` [m],
        ``max_rejections``, ``stage_counts`` and ``stage_candidates`` per RSA stage,
        ``n_bodies``, ``nucleus_density`` [1/m^3]. Empty for given nuclei.
    """

    size: np.ndarray
    nuclei: np.ndarray
    volume: np.ndarray
    mass: np.ndarray
    density: float
    facet_bodies: np.ndarray
    facet_area: np.ndarray
    facet_centroid: np.ndarray
    facet_frame: np.ndarray
    facet_length: np.ndarray
    facet_vertex_offsets: np.ndarray
    facet_vertices: np.ndarray
    boundaries: dict = field(default_factory=dict)
    on_face: dict = field(default_factory=dict)
    cells: dict = field(default_factory=dict)
    generation: dict = field(default_factory=dict)

    @property
    def n_bodies(self) -> int:
        return int(self.nuclei.shape[0])

    @property
    def n_facets(self) -> int:
        return int(self.facet_bodies.shape[0])

    @property
    def specimen_volume(self) -> float:
        return float(np.prod(self.size))
