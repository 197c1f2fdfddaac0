"""One realization end to end: seed → geometry → random field → facet law → simulation."""

from __future__ import annotations

from typing import Any

import numpy as np

from ratescale.discrete.options import SolverOptions
from ratescale.discrete.result import Result
from ratescale.discrete.simulate import Progress, simulate
from ratescale.errors import InputError


def _size(size: Any, thickness: float) -> tuple[float, float, float]:
    if isinstance(size, (int, float)):
        dims = (float(size), float(size), float(thickness))
    else:
        dims = tuple(float(x) for x in size)
        if len(dims) != 3:
            raise InputError(f"size {size!r} must be D (metres) or a triple (D, L, b)")
    if not all(np.isfinite(d) and d > 0 for d in dims):
        raise InputError(f"specimen size {dims!r} must be positive finite lengths [m]")
    return dims


def build_realization(*, size, seed, thickness: float = 10e-6, l_min: float = 6e-6,
                      material=None, field=None, uniform_field: bool = False, bare_faces=()):
    """Geometry, field and law of one realization (what :func:`simulate_realization` runs).

    ``bare_faces`` (names from ``meso.structure.FACE_NAMES``) get no nuclei; their cells are
    cut by the face (:func:`ratescale.meso.geometry.generate`). Loaded faces left bare need
    ``SolverOptions(grip_bodies="cells")``.

    Returns
    -------
    meso : Mesostructure
    law : FacetLaw
    info : dict
        JSON scalars (seed, field description, mean of h).
    """
    from ratescale.discrete.law import FacetLaw
    from ratescale.discrete.material import default_material
    from ratescale.meso import fields as meso_fields
    from ratescale.meso.geometry import generate

    dims = _size(size, thickness)
    rng = np.random.default_rng(seed)
    meso = generate(dims, l_min, rng, bare_faces=bare_faces)
    # The backend is provenance: the two give the same cells to rounding, not bit for bit.
    info: dict = {"l_min_m": float(l_min), "tessellation": meso.generation["tessellation"]}
    if bare_faces:
        info["bare_faces"] = ",".join(meso.generation["bare_faces"])
    if uniform_field:
        h = np.ones(meso.n_facets)
        info["field"] = "uniform"
    else:
        spec = meso_fields.FieldSpec() if field is None else field
        sample = meso_fields.sample(meso.facet_centroid, meso.size, spec, rng)
        h = sample.h
        info.update(field="random", field_modes=int(sample.n_modes))
    law = FacetLaw.build(default_material() if material is None else material,
                         meso.facet_length, h)
    if isinstance(seed, np.random.SeedSequence):
        info["seed_entropy"] = str(seed.entropy)
        info["seed_spawn_key"] = [int(k) for k in seed.spawn_key]
    else:
        info["seed"] = int(seed)
    info["h_mean"] = float(np.mean(h))
    return meso, law, info


def simulate_realization(*, size, strain_rate: float, seed, thickness: float = 10e-6,
                         l_min: float = 6e-6, material=None, field=None,
                         options: SolverOptions | None = None,
                         progress: Progress | None = None, uniform_field: bool = False,
                         bare_faces=()) -> Result:
    """Generate and simulate one specimen.

    Parameters
    ----------
    size : float or (3,) float
        D (a D × D × ``thickness`` slab) or (D, L, b) [m].
    strain_rate : float
        ε̇ > 0 [1/s].
    seed : int or numpy.random.SeedSequence
        ``rng = np.random.default_rng(seed)`` drives the nuclei and then the field, in that order.
    thickness, l_min : float
        [m].
    material : Material, optional
        Default :func:`ratescale.discrete.material.default_material`.
    field : FieldSpec, optional
        Default ``FieldSpec()`` (spec §8.D).
    options : SolverOptions, optional
    progress : callable(fraction, info), optional
    uniform_field : bool
        Use h = 1 on every facet (the field is then not sampled).
    bare_faces : iterable of str
        Faces without nuclei (see :func:`build_realization`).

    Returns
    -------
    Result
        ``info`` also holds the seed, the field description and the mean of h.
    """
    meso, law, info = build_realization(size=size, seed=seed, thickness=thickness, l_min=l_min,
                                        material=material, field=field,
                                        uniform_field=uniform_field, bare_faces=bare_faces)
    result = simulate(meso, law, strain_rate, options or SolverOptions(), progress)
    result.info.update(info)
    return result
