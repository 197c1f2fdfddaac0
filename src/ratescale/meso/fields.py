"""Gauss–Weibull random field of facet strengths (spec §4, Eqs. 20–22; §8.D).

One realization of the dimensionless field h(x) that scales the facet strengths
(f_t = f̄_t h, f_s = f̄_s h) and, squared, the fracture energies (Eqs. 20–21).

Procedure (spec §4 "Generation procedure", §8.D):

1. A regular grid of spacing ``grid_spacing`` (default l_a/4) covers the specimen plus a
   ``margin`` (default l_a) on every side, over (x1, x2) by default or (x1, x2, x3).
2. The squared-exponential correlation ρ(δx) = exp(−(δx/l_a)²) (Eq. 22) is *separable*:
   ρ(x − x') = Π_k exp(−(δx_k/l_a)²), so the grid correlation matrix is the Kronecker product
   C = C_1 ⊗ C_2 (⊗ C_3) of 1-D matrices. Its eigenpairs are products of 1-D eigenpairs,
   λ = λ_1,i λ_2,j, φ = φ_1,i ⊗ φ_2,j, found from one small ``eigh`` per axis.
3. The modes of largest λ are kept until their sum reaches ``trace_fraction`` of tr C.
4. ξ_r ~ N(0, 1), independent, drawn from the caller's ``numpy.random.Generator``.
5. EOLE onto the facet centroids x^c:  ĥ(x^c) = Σ_r ξ_r/√λ_r φ_rᵀ C_{x^c,grid}.  Because
   C_{x^c,grid} = c_1(x^c_1) ⊗ c_2(x^c_2), the projection factors per axis:
   φ_rᵀ C_{x^c,grid} = Π_k (φ_k,i_kᵀ c_k(x^c_k)), so the cost is O(facets × (modes per axis)^d)
   and no dense facets × grid matrix is formed.
6. h = F_GW⁻¹(Φ(ĥ)) with the grafted Gauss–Weibull marginal of Eqs. (2a, 2b) (mean 1, CoV
   0.2, m = 30, P_gr = 5e-4), evaluated through the upper tail for ĥ > 0 so that it stays
   finite and accurate for |ĥ| up to ~37.

Symbols: l_a correlation length [m]; ĥ the standard Gaussian field; h the transformed field.
No variance renormalisation and no Nataf correction (spec §8.D.5): the point variance of ĥ is
1 − ε(x) with the small truncation error ε(x) = 1 − Σ_r (φ_rᵀ C_{x,grid})²/λ_r, available from
:func:`point_variance_error`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np
from ratescale.errors import InputError

__all__ = [
    "FieldSpec",
    "FieldBasis",
    "FieldSample",
    "field_basis",
    "gaussian_field",
    "point_variance_error",
    "gaussian_covariance",
    "marginal",
    "to_marginal",
    "sample",
]

#: Largest number of grid nodes along one axis: the 1-D ``eigh`` is O(n³) and the 1-D
#: matrices O(n²); 4000 nodes (a 24 mm specimen at l_a/4 = 6 µm) is ~0.1 GB and a few seconds.
MAX_NODES_PER_AXIS = 4000

#: Facets projected per block: bounds the (block × modes) temporaries to a few tens of MB.
_BLOCK = 16384

#: Grid nodes farther than this many l_a from a point are skipped in its 1-D projection:
#: their correlation exp(−36) = 2.3e-16 is below double rounding of the leading terms.
_CUTOFF = 6.0

_METHODS = ("eole",)
_SAMPLINGS = ("mc",)
_LENGTH_KEYS = ("correlation_length", "grid_spacing", "margin")


@dataclass(frozen=True)
class FieldSpec:
    """Parameters of the random field (SI units).

    Attributes
    ----------
    correlation_length : float
        l_a of Eq. (22) [m].
    grid_spacing : float or None
        Spacing of the regular EOLE grid [m]; ``None`` means l_a/4 (spec §8.D.2).
    margin : float or None
        Extension of the grid beyond the specimen on every side [m]; ``None`` means l_a.
    trace_fraction : float
        Keep the largest modes until their eigenvalues sum to this fraction of tr C, in (0, 1].
    dimension : int
        2: field over (x1, x2) (default, spec §8.D.1); 3: over (x1, x2, x3).
    mean, cov : float
        Mean and coefficient of variation of the marginal of h [-].
    weibull_modulus : float
        Tail exponent m of the grafted distribution [-].
    grafting_probability : float
        P_gr of the grafted distribution [-].
    method : str
        ``"eole"`` (the only generator implemented).
    sampling : str
        ``"mc"``: independent standard normal ξ (the only one implemented).
    """

    correlation_length: float = 24e-6
    grid_spacing: float | None = None
    margin: float | None = None
    trace_fraction: float = 0.99
    dimension: int = 2
    mean: float = 1.0
    cov: float = 0.2
    weibull_modulus: float = 30.0
    grafting_probability: float = 5e-4
    method: str = "eole"
    sampling: str = "mc"

    def __post_init__(self) -> None:
        def positive(name: str, value: Any, allow_none: bool = False, allow_zero: bool = False):
            if value is None and allow_none:
                return
            numeric = (int, float, np.floating, np.integer)
            if isinstance(value, bool) or not isinstance(value, numeric):
                raise InputError(f"field {name}={value!r} must be a number")
            ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
            if not ok:
                what = "non-negative" if allow_zero else "positive"
                raise InputError(f"field {name}={value!r} must be a {what} finite number")

        positive("correlation_length", self.correlation_length)
        positive("grid_spacing", self.grid_spacing, allow_none=True)
        positive("margin", self.margin, allow_none=True, allow_zero=True)
        positive("trace_fraction", self.trace_fraction)
        if not self.trace_fraction <= 1.0:
            raise InputError(f"field trace_fraction={self.trace_fraction!r} must lie in (0, 1]")
        if (
            isinstance(self.dimension, bool)
            or not isinstance(self.dimension, (int, np.integer))
            or self.dimension not in (2, 3)
        ):
            raise InputError(f"field dimension={self.dimension!r} must be 2 or 3")
        positive("mean", self.mean)
        positive("cov", self.cov)
        positive("weibull_modulus", self.weibull_modulus)
        positive("grafting_probability", self.grafting_probability)
        if not self.grafting_probability < 1.0:
            raise InputError(
                f"field grafting_probability={self.grafting_probability!r} must lie in (0, 1)"
            )
        if self.method not in _METHODS:
            extra = (
                " (the GSTools generator is not implemented)" if self.method == "gstools" else ""
            )
            raise InputError(f"field method={self.method!r}{extra}; allowed: {', '.join(_METHODS)}")
        if self.sampling not in _SAMPLINGS:
            raise InputError(
                f"field sampling={self.sampling!r}; allowed: {', '.join(_SAMPLINGS)}"
            )

    @property
    def spacing(self) -> float:
        """The grid spacing actually used [m]."""
        return self.correlation_length / 4 if self.grid_spacing is None else float(self.grid_spacing)

    @property
    def grid_margin(self) -> float:
        """The grid margin actually used [m]."""
        return self.correlation_length if self.margin is None else float(self.margin)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "FieldSpec":
        """Build a spec from a mapping (the ``[field]`` table of a campaign TOML).

        Lengths may be floats in metres or strings with a unit (``"24um"``). Unknown keys raise
        :class:`~ratescale.errors.InputError` naming the key and the allowed ones.
        """
        if not isinstance(mapping, Mapping):
            raise InputError(f"field table must be a mapping of keys to values, got {mapping!r}")
        allowed = [f.name for f in fields(cls)]
        values: dict[str, Any] = {}
        for key, value in mapping.items():
            if key not in allowed:
                raise InputError(f"unknown field key {key!r}; allowed: {', '.join(allowed)}")
            if key in _LENGTH_KEYS and isinstance(value, str):
                from ratescale.units import parse_size

                value = parse_size(value)
            values[key] = value
        return cls(**values)


@dataclass(frozen=True)
class FieldBasis:
    """The truncated separable spectral basis of one specimen size (deterministic).

    Attributes
    ----------
    axes : tuple of (n_k,) float
        Grid node coordinates along each field axis [m].
    eigenvalues : tuple of (n_k,) float
        1-D eigenvalues per axis, descending, clipped at 0.
    eigenvectors : tuple of (n_k, n_k) float
        Matching orthonormal 1-D eigenvectors (columns).
    modes : (r, d) int
        Per-axis indices (i_1, …, i_d) of the kept Kronecker modes, by descending eigenvalue.
    mode_eigenvalues : (r,) float
        λ_r = Π_k λ_k,i_k of the kept modes.
    kept_fraction : float
        Σ_r λ_r / tr C (≥ the spec's ``trace_fraction``).
    correlation_length : float
        l_a [m].
    """

    axes: tuple[np.ndarray, ...]
    eigenvalues: tuple[np.ndarray, ...]
    eigenvectors: tuple[np.ndarray, ...]
    modes: np.ndarray
    mode_eigenvalues: np.ndarray
    kept_fraction: float
    correlation_length: float

    @property
    def n_modes(self) -> int:
        """Number of kept modes r."""
        return int(self.mode_eigenvalues.size)

    @property
    def grid_shape(self) -> tuple[int, ...]:
        """Number of grid nodes per field axis."""
        return tuple(a.size for a in self.axes)

    @property
    def dimension(self) -> int:
        return len(self.axes)


@dataclass(frozen=True)
class FieldSample:
    """One realization of the field on facet centroids.

    Attributes
    ----------
    h : (m,) float
        Transformed field (Gauss–Weibull marginal) [-].
    gaussian : (m,) float
        The standard Gaussian field ĥ before the transform [-].
    n_modes : int
        Number of kept modes r.
    kept_fraction : float
        Fraction of tr C carried by the kept modes.
    grid_shape : tuple of int
        Grid nodes per field axis.
    """

    h: np.ndarray
    gaussian: np.ndarray
    n_modes: int
    kept_fraction: float
    grid_shape: tuple[int, ...]


def _check_size(size: Any) -> np.ndarray:
    arr = np.asarray(size, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(f"specimen size {size!r} must be three positive finite lengths [m]")
    return arr


def _grid_axis(length: float, spacing: float, margin: float, axis: int) -> np.ndarray:
    """Nodes at exactly ``spacing`` covering [−margin, length + margin], centred on the box."""
    extent = length + 2 * margin
    steps = int(math.ceil(extent / spacing - 1e-9))
    n = steps + 1
    if n > MAX_NODES_PER_AXIS:
        raise InputError(
            f"field grid along x{axis + 1} would need {n} nodes (length {length:g} m, spacing "
            f"{spacing:g} m); at most {MAX_NODES_PER_AXIS} are allowed — increase grid_spacing"
        )
    overhang = steps * spacing - extent
    return -margin - overhang / 2 + spacing * np.arange(n)


def _corr_1d(a: np.ndarray, b: np.ndarray, la: float) -> np.ndarray:
    """ρ_1(a_i − b_j) = exp(−((a_i − b_j)/l_a)²), shape (len(a), len(b)), in place."""
    d = np.subtract.outer(a / la, b / la)
    np.square(d, out=d)
    np.negative(d, out=d)
    return np.exp(d, out=d)


def field_basis(size: Any, spec: FieldSpec) -> FieldBasis:
    """Grid, 1-D eigen-decompositions and truncated Kronecker modes for one specimen size.

    Parameters
    ----------
    size : (3,) float
        Specimen dimensions (D, L, b) [m]; the field uses the first ``spec.dimension`` of them.
    spec : FieldSpec

    Returns
    -------
    FieldBasis
        Deterministic: depends only on ``size`` and ``spec``, so it can be reused for every
        realization of that size.
    """
    size_arr = _check_size(size)
    la = float(spec.correlation_length)
    axes, vals, vecs = [], [], []
    for k in range(spec.dimension):
        x = _grid_axis(float(size_arr[k]), spec.spacing, spec.grid_margin, k)
        w, v = np.linalg.eigh(_corr_1d(x, x, la))
        # eigh returns ascending order; the tiny negative eigenvalues are round-off of a
        # positive semi-definite matrix and are never kept.
        axes.append(x)
        vals.append(np.clip(w[::-1], 0.0, None))
        vecs.append(np.ascontiguousarray(v[:, ::-1]))
    # tr C = Π_k tr C_k = Π_k n_k (unit diagonal).
    trace = float(np.prod([x.size for x in axes]))
    grid = np.meshgrid(*vals, indexing="ij")
    prod = np.ones_like(grid[0])
    for g in grid:
        prod = prod * g
    flat = prod.ravel()
    order = np.argsort(-flat, kind="stable")
    cum = np.cumsum(flat[order])
    target = spec.trace_fraction * trace
    # Smallest r with Σ_{i<r} λ_i ≥ target; the relative slack absorbs round-off in the sum
    # (for trace_fraction = 1 the sum reaches tr C only up to rounding).
    r = int(np.searchsorted(cum, target * (1 - 1e-12), side="left")) + 1
    r = min(r, flat.size)
    keep = order[:r]
    modes = np.stack(np.unravel_index(keep, prod.shape), axis=1).astype(np.intp)
    return FieldBasis(
        axes=tuple(axes),
        eigenvalues=tuple(vals),
        eigenvectors=tuple(vecs),
        modes=modes,
        mode_eigenvalues=flat[keep].copy(),
        kept_fraction=float(cum[r - 1] / trace),
        correlation_length=la,
    )


def _check_centroids(centroids: Any) -> np.ndarray:
    x = np.asarray(centroids, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise InputError(f"facet centroids must have shape (m, 3), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InputError("facet centroids contain non-finite coordinates")
    return x


def _check_inside(x: np.ndarray, basis: FieldBasis) -> None:
    # Outside the grid the EOLE estimate decays towards 0 and loses its variance: a centroid
    # there means the caller passed the wrong size or units.
    for k, ax in enumerate(basis.axes):
        if x.shape[0] == 0:
            return
        lo, hi = float(x[:, k].min()), float(x[:, k].max())
        tol = 1e-9 * (ax[-1] - ax[0])
        if lo < ax[0] - tol or hi > ax[-1] + tol:
            raise InputError(
                f"facet centroids span x{k + 1} in [{lo:g}, {hi:g}] m, outside the field grid "
                f"[{ax[0]:g}, {ax[-1]:g}] m; check the specimen size and units (metres)"
            )


def _project_axis(xk: np.ndarray, nodes: np.ndarray, phi: np.ndarray, la: float) -> np.ndarray:
    """p(x) = φᵀ c(x) along one axis, (len(xk), phi.shape[1]), from a window of nearby nodes.

    The grid is regular, so every point needs only the ``w`` nodes within ±_CUTOFF·l_a
    (≈ 50 of 143 at 800 µm). Points are grouped by the first node of their window and each
    group is one BLAS product (g × w) @ (w × u): 3× fewer exponentials and flops than the
    full (points × nodes) product, with the same result to ~1e-16.
    """
    n = nodes.size
    spacing = (nodes[-1] - nodes[0]) / (n - 1) if n > 1 else 1.0
    half = int(math.ceil(_CUTOFF * la / spacing))
    w = min(2 * half + 2, n)
    if w == n:
        return _corr_1d(xk, nodes, la) @ phi
    start = np.floor((xk - nodes[0]) / spacing).astype(np.intp) - half
    np.clip(start, 0, n - w, out=start)
    order = np.argsort(start, kind="stable")
    starts, first = np.unique(start[order], return_index=True)
    bounds = np.append(first, order.size)
    out = np.empty((xk.size, phi.shape[1]))
    for j, lo, hi in zip(starts, bounds[:-1], bounds[1:]):
        idx = order[lo:hi]
        out[idx] = _corr_1d(xk[idx], nodes[j : j + w], la) @ phi[j : j + w]
    return out


def _contract(
    x: np.ndarray, basis: FieldBasis, coeff: np.ndarray, square: bool
) -> np.ndarray:
    """Σ_r coeff_r Π_k p_k,i_k(x) (or with p² if ``square``), per point, blockwise.

    p_k,i(x) = φ_k,iᵀ c_k(x_k) is the 1-D projection; only the leading columns that any kept
    mode uses are formed. ``coeff`` is scattered into a dense (u_1, …, u_d) tensor so that the
    sum over modes becomes d small matrix products per block.
    """
    d = basis.dimension
    la = basis.correlation_length
    used = [int(basis.modes[:, k].max()) + 1 for k in range(d)]
    tensor = np.zeros(used)
    tensor[tuple(basis.modes[:, k] for k in range(d))] = coeff
    # Contiguous copies: BLAS is several times slower on the strided column slice.
    phis = [np.ascontiguousarray(basis.eigenvectors[k][:, : used[k]]) for k in range(d)]
    first = int(np.argmax(used))
    rest = [k for k in range(d) if k != first]
    front = np.moveaxis(tensor, first, 0).reshape(used[first], -1)
    out = np.empty(x.shape[0])
    for start in range(0, x.shape[0], _BLOCK):
        xb = x[start : start + _BLOCK]
        proj = []
        for k in range(d):
            p = _project_axis(xb[:, k], basis.axes[k], phis[k], la)
            proj.append(p * p if square else p)
        # First contract, with one BLAS product, the axis that uses the most modes, so the
        # intermediate (b, Π_{k≠first} u_k) stays small; then fold the others in, last first.
        acc = proj[first] @ front  # (b, Π_{k≠first} u_k)
        acc = acc.reshape((xb.shape[0],) + tuple(used[k] for k in rest))
        for k in reversed(rest):
            # acc has shape (b, u_…, u_k); multiply by P_k over its last axis and sum.
            acc = np.einsum("b...i,bi->b...", acc, proj[k])
        out[start : start + xb.shape[0]] = acc
    return out


def gaussian_field(
    centroids: Any,
    size: Any,
    spec: FieldSpec,
    rng: np.random.Generator,
    *,
    basis: FieldBasis | None = None,
) -> np.ndarray:
    """Standard Gaussian EOLE field ĥ at the facet centroids.

    Parameters
    ----------
    centroids : (m, 3) float
        Facet centroids [m], inside the grid (specimen plus margin).
    size : (3,) float
        Specimen dimensions [m].
    spec : FieldSpec
    rng : numpy.random.Generator
        Source of the r standard normals ξ (drawn as one ``standard_normal(r)`` call, so the
        same generator state gives a bit-identical field).
    basis : FieldBasis, optional
        Precomputed :func:`field_basis` for this ``size`` and ``spec`` (reuse across
        realizations of one size).

    Returns
    -------
    (m,) float
        ĥ, zero mean, point variance 1 − ε(x) (see :func:`point_variance_error`).
    """
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    x = _check_centroids(centroids)
    if basis is None:
        basis = field_basis(size, spec)
    _check_inside(x, basis)
    xi = rng.standard_normal(basis.n_modes)
    return _contract(x, basis, xi / np.sqrt(basis.mode_eigenvalues), square=False)


def point_variance_error(
    centroids: Any, size: Any, spec: FieldSpec, *, basis: FieldBasis | None = None
) -> np.ndarray:
    """Truncation error of the point variance, ε(x) = 1 − Σ_r (φ_rᵀ C_{x,grid})²/λ_r.

    Returns
    -------
    (m,) float
        ε at each centroid; Var ĥ(x) = 1 − ε(x) exactly.
    """
    x = _check_centroids(centroids)
    if basis is None:
        basis = field_basis(size, spec)
    _check_inside(x, basis)
    return 1.0 - _contract(x, basis, 1.0 / basis.mode_eigenvalues, square=True)


def gaussian_covariance(
    a: Any, b: Any, size: Any, spec: FieldSpec, *, basis: FieldBasis | None = None
) -> np.ndarray:
    """Exact covariance Cov[ĥ(a_j), ĥ(b_j)] = Σ_r p_r(a_j) p_r(b_j)/λ_r of the EOLE field.

    Parameters
    ----------
    a, b : (m, 3) float
        Point pairs [m].

    Returns
    -------
    (m,) float
        The covariance the generator actually produces (compare with ρ(|a − b|), Eq. 22).
    """
    xa, xb = _check_centroids(a), _check_centroids(b)
    if xa.shape != xb.shape:
        raise InputError(f"point arrays must have the same shape, got {xa.shape} and {xb.shape}")
    if basis is None:
        basis = field_basis(size, spec)
    _check_inside(xa, basis)
    _check_inside(xb, basis)
    la = basis.correlation_length
    cols = [basis.modes[:, k] for k in range(basis.dimension)]
    pa = np.ones((xa.shape[0], basis.n_modes))
    pb = np.ones_like(pa)
    # O(m × r): fine for the modest point counts a covariance check needs.
    for k in range(basis.dimension):
        pa *= (_corr_1d(xa[:, k], basis.axes[k], la) @ basis.eigenvectors[k])[:, cols[k]]
        pb *= (_corr_1d(xb[:, k], basis.axes[k], la) @ basis.eigenvectors[k])[:, cols[k]]
    return np.einsum("mr,mr,r->m", pa, pb, 1.0 / basis.mode_eigenvalues)


@functools.lru_cache(maxsize=32)
def _marginal_cached(mean: float, cov: float, m: float, p_gr: float):
    # from_moments solves a 2×2 nonlinear system with quadratures (tens of ms): once per spec.
    from ratescale.stats.grafted import GraftedGaussWeibull

    return GraftedGaussWeibull.from_moments(mean=mean, cov=cov, m=m, p_gr=p_gr)


def marginal(spec: FieldSpec):
    """The grafted Gauss–Weibull marginal of h for ``spec`` (Eqs. 2a, 2b; spec §1 table).

    Returns
    -------
    ratescale.stats.grafted.GraftedGaussWeibull
        μ_G, δ_G solved so that the whole distribution has ``spec.mean`` and ``spec.cov``
        (cached per parameter set).
    """
    return _marginal_cached(
        float(spec.mean), float(spec.cov), float(spec.weibull_modulus),
        float(spec.grafting_probability),
    )


def to_marginal(gaussian: Any, spec: FieldSpec, *, distribution=None) -> np.ndarray:
    """Isoprobabilistic transform h = F_GW⁻¹(Φ(ĥ)) (spec §4 step 5).

    Evaluated as ``distribution.ppf_from_normal(ĥ)``, which works with ln Φ(ĥ) and ln Φ(−ĥ):
    forming Φ(ĥ) first would round to 1 for ĥ ≳ 8.3 (h = ∞) and to 0 for ĥ ≲ −38 (h = 0),
    and lose relative accuracy of 1 − Φ well before.

    Parameters
    ----------
    gaussian : (m,) float
        Standard Gaussian field values ĥ.
    spec : FieldSpec
    distribution : optional
        An object with ``ppf_from_normal``; defaults to :func:`marginal` of ``spec``.

    Returns
    -------
    (m,) float
        h, positive and finite for finite ĥ.
    """
    g = np.asarray(gaussian, dtype=float)
    dist = marginal(spec) if distribution is None else distribution
    return np.asarray(dist.ppf_from_normal(g), dtype=float)


def sample(
    centroids: Any,
    size: Any,
    spec: FieldSpec,
    rng: np.random.Generator,
    *,
    basis: FieldBasis | None = None,
    distribution=None,
) -> FieldSample:
    """One realization of the Gauss–Weibull field h on facet centroids.

    Parameters
    ----------
    centroids : (m, 3) float
        Facet centroids [m].
    size : (3,) float
        Specimen dimensions (D, L, b) [m].
    spec : FieldSpec
    rng : numpy.random.Generator
        The realization's generator; same state → bit-identical field.
    basis : FieldBasis, optional
        Reuse a :func:`field_basis` of this size.
    distribution : optional
        Reuse a :func:`marginal` of this spec.

    Returns
    -------
    FieldSample
        ``h`` (m,) and the Gaussian field with diagnostics.
    """
    if basis is None:
        basis = field_basis(size, spec)
    g = gaussian_field(centroids, size, spec, rng, basis=basis)
    h = to_marginal(g, spec, distribution=distribution)
    return FieldSample(
        h=h,
        gaussian=g,
        n_modes=basis.n_modes,
        kept_fraction=basis.kept_fraction,
        grid_shape=basis.grid_shape,
    )
