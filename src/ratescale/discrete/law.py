"""Facet damage law of the discrete model, ``docs/equations.md`` §3 (Eqs. 13–19) and §8.C.

Symbols (per facet, strains in the facet frame (n, l, m), SI units):

* ``e_n, e_l, e_m`` – facet strains; e_T = √(e_l² + e_m²).
* ``eps_eq`` = √(e_n² + α e_T²) (Eq. 14); ``psi`` = atan2(e_n, √α e_T), so sin ψ = e_n/ε_eq and
  cos ψ = √α e_T/ε_eq.
* ``f_eq(psi)`` – equivalent strength on the tension–shear hyperbola (Eq. 16, rationalised form),
  scaled by the random field value h through f_t and f_s (Eq. 20).
* ``psi0`` = −arctan(ζ√α) – below it (compression) damage does not grow (§8.C.4, 11).
* ``K(psi)`` = −K_t[1 − ((ψ − π/2)/(ψ0 − π/2))^{n_t}] (Eq. 18), with K_t, K_s (Eq. 19, Eliáš
  code form) from the *mean* strengths, hence independent of h; this makes G ∝ h² (Eq. 21).
* ``chi`` – history variable of Eq. (17) built from the running maxima of e_n and e_T.
* ``sigma_eq`` = f_eq exp[K⟨χ − f_eq/E0⟩/f_eq]; ω = max(ω_old, 1 − σ_eq/(E0 ε_eq), 0) (Eq. 15).
* Tractions t = (1 − ω) diag(E0, αE0, αE0) e (Eq. 13).

The law is a pure function: :meth:`FacetLaw.evaluate` returns the tractions and the *trial*
history, which the caller commits only when its time step has converged (§8.C.12). A numba
kernel does the work; :func:`evaluate_reference` is the plain numpy transcription kept as the
oracle for the tests.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from ratescale.discrete.material import Material
from ratescale.errors import InputError

_HALF_PI = 0.5 * math.pi
#: Below this many facets the kernel runs on one thread (thread start-up costs more than it
#: saves, and on a shared machine a second thread can stall a small call for a whole time slice).
PARALLEL_MIN_FACETS = 4096


@dataclass(frozen=True)
class FacetState:
    """History variables of all facets (committed or trial).

    Attributes
    ----------
    e_n_max : (m,) float
        Running maximum of the signed normal strain, starting at 0 [-].
    e_t_max : (m,) float
        Running maximum of the tangential strain magnitude e_T, starting at 0 [-].
    omega : (m,) float
        Damage ω in [0, 1], never decreasing [-].
    """

    e_n_max: np.ndarray
    e_t_max: np.ndarray
    omega: np.ndarray

    @classmethod
    def zeros(cls, n_facets: int) -> FacetState:
        """The virgin state of ``n_facets`` facets."""
        return cls(np.zeros(n_facets), np.zeros(n_facets), np.zeros(n_facets))


@dataclass(frozen=True)
class FacetLaw:
    """Per-facet constants of the damage law and its vectorised update.

    Build it with :meth:`build`; the attributes are read-only arrays over the m facets.

    Attributes
    ----------
    lengths : (m,) float
        Nucleus distances l_ij [m].
    h : (m,) float
        Random-field value per facet [-] (1 without a field).
    ft : (m,) float
        Tensile strength f̄t·h per facet [Pa]; f_s = η f_t with the scalar η.
    Kt, Ks : (m,) float
        Initial softening slopes in tension and shear (Eq. 19, mean values, Ks ≤ 0.99 Kt) [Pa].
    n_t : (m,) float
        Exponent of K(ψ), Eq. (18) [-].
    stiffness : (3,) float
        Elastic diagonal (E0, αE0, αE0) [Pa]; the secant is (1 − ω)·stiffness.
    E0, alpha, eta, mu, psi0 : float
        Normal modulus [Pa], stiffness ratio, f̄s/f̄t, friction, compression limit ψ0 [rad].
    n_shear_capped : int
        Number of facets whose Ks ≥ Kt was capped to 0.99 Kt (§8.C.6).
    """

    lengths: np.ndarray
    h: np.ndarray
    ft: np.ndarray
    Kt: np.ndarray
    Ks: np.ndarray
    n_t: np.ndarray
    stiffness: np.ndarray
    E0: float
    alpha: float
    eta: float
    mu: float
    psi0: float
    n_shear_capped: int

    @classmethod
    def build(
        cls, material: Material, lengths: np.ndarray, h: np.ndarray | None = None
    ) -> FacetLaw:
        """Per-facet constants from the material, the facet lengths and the field values.

        Parameters
        ----------
        material : Material
            Mean material parameters.
        lengths : (m,) array_like
            Nucleus distances l_ij [m], positive.
        h : (m,) array_like, optional
            Random-field value per facet (positive); scales f_t and f_s (Eq. 20). Default 1.

        Raises
        ------
        InputError
            If a length or h is not positive and finite, or if the longest facet would snap back:
            l_ij ≥ 2 l_t (tension) or l_ij ≥ 2 α l_s (shear). The message names the largest
            l_ij and the limit.
        """
        lengths = np.array(lengths, dtype=np.float64, copy=True).reshape(-1)
        m = lengths.size
        if h is None:
            h = np.ones(m)
        else:
            h = np.array(h, dtype=np.float64, copy=True).reshape(-1)
            if h.size != m:
                raise InputError(f"h has {h.size} values but there are {m} facet lengths")
        if m and not (np.all(np.isfinite(lengths)) and lengths.min() > 0):
            bad = float(lengths[~(np.isfinite(lengths) & (lengths > 0))][0])
            raise InputError(f"facet length {bad!r} m must be positive and finite")
        if m and not (np.all(np.isfinite(h)) and h.min() > 0):
            bad = float(h[~(np.isfinite(h) & (h > 0))][0])
            raise InputError(f"random-field value h = {bad!r} must be positive and finite")

        E0, alpha = material.E0, material.alpha
        lt, ls = material.tensile_length, material.shear_length
        l_max = float(lengths.max()) if m else 0.0
        if l_max >= 2 * lt:
            raise InputError(
                f"facet length l_ij = {l_max * 1e6:.6g} um snaps back in tension: it must be "
                f"below 2 l_t = 2 E0 Gt/ft^2 = {2 * lt * 1e6:.6g} um (raise Gt or lower ft, or "
                f"use a smaller grain size)"
            )
        if l_max >= 2 * alpha * ls:
            raise InputError(
                f"facet length l_ij = {l_max * 1e6:.6g} um snaps back in shear: it must be "
                f"below 2 alpha l_s = 2 alpha E0 Gs/fs^2 = {2 * alpha * ls * 1e6:.6g} um "
                f"(raise Gs or lower fs, or use a smaller grain size)"
            )
        Kt = 2 * E0 * lengths / (2 * lt - lengths)
        Ks = 2 * alpha * E0 * lengths / (2 * alpha * ls - lengths)
        capped = Ks >= Kt
        Ks = np.where(capped, 0.99 * Kt, Ks)
        psi0 = -math.atan(material.zeta * math.sqrt(alpha))
        # ψ0 < 0 so the log base 1 − 2ψ0/π > 1; Ks < Kt keeps the argument above 1.
        n_t = np.log(Kt / (Kt - Ks)) / math.log(1 - 2 * psi0 / math.pi)
        return cls(
            lengths=_frozen(lengths),
            h=_frozen(h),
            ft=_frozen(material.ft * h),
            Kt=_frozen(Kt),
            Ks=_frozen(Ks),
            n_t=_frozen(n_t),
            stiffness=_frozen(np.array([E0, alpha * E0, alpha * E0])),
            E0=E0,
            alpha=alpha,
            eta=material.fs / material.ft,
            mu=material.mu,
            psi0=psi0,
            n_shear_capped=int(capped.sum()),
        )

    @property
    def elastic_ratio(self) -> float:
        """:func:`elastic_ratio` of this law's constants."""
        return elastic_ratio(self.eta, self.mu, self.alpha, self.psi0)

    @property
    def n_facets(self) -> int:
        """Number of facets m."""
        return self.lengths.size

    def initial_state(self) -> FacetState:
        """The virgin history (all maxima and damage zero)."""
        return FacetState.zeros(self.n_facets)

    def f_eq(self, psi: np.ndarray) -> np.ndarray:
        """Equivalent strength f_eq(ψ) of every facet, Eq. (16) times h [Pa].

        Parameters
        ----------
        psi : (m,) or scalar float
            Loading direction [rad], above the asymptote −arctan(√α/μ).
        """
        psi = np.asarray(psi, dtype=np.float64)
        return _f_eq(np.sin(psi), np.cos(psi), self.ft, self.eta, self.mu, self.alpha)

    def softening_slope(self, psi: np.ndarray) -> np.ndarray:
        """Initial softening slope K(ψ) of every facet, Eq. (18) [Pa] (negative above ψ0)."""
        psi = np.asarray(psi, dtype=np.float64)
        ratio = (psi - _HALF_PI) / (self.psi0 - _HALF_PI)
        return -self.Kt * (1.0 - ratio**self.n_t)

    def secant_diagonal(self, state: FacetState) -> np.ndarray:
        """Secant facet stiffness (1 − ω)·(E0, αE0, αE0), shape (m, 3) [Pa]."""
        return (1.0 - state.omega)[:, None] * self.stiffness[None, :]

    def evaluate(
        self, strain: np.ndarray, state: FacetState
    ) -> tuple[np.ndarray, FacetState]:
        """Tractions and trial history for the facet strains ``strain`` (numba kernel).

        Parameters
        ----------
        strain : (m, 3) float
            Facet strains (e_n, e_l, e_m) in the facet frame [-].
        state : FacetState
            Committed history of the last converged step (not modified).

        Returns
        -------
        traction : (m, 3) float
            (t_n, t_l, t_m) [Pa].
        trial : FacetState
            History including this strain; commit it only if the step converged.
        """
        strain = self._check(strain, state)
        args = (strain, state.e_n_max, state.e_t_max, state.omega, self.ft, self.Kt, self.n_t,
                self.E0, self.alpha, self.eta, self.mu, self.psi0, self.elastic_ratio)
        threads = numba.get_num_threads()
        if self.n_facets < PARALLEL_MIN_FACETS and threads > 1:
            # The prange kernel on one thread beats a plain range loop (measured ~2x, see
            # docs/decisions/law.md), so small calls use it with the thread count lowered.
            numba.set_num_threads(1)
            try:
                traction, en, et, om = _kernel(*args)
            finally:
                numba.set_num_threads(threads)
        else:
            traction, en, et, om = _kernel(*args)
        return traction, FacetState(en, et, om)

    def evaluate_with_forces(
        self, u: np.ndarray, geometry, weight: np.ndarray, state: FacetState,
    ) -> tuple[np.ndarray, np.ndarray, FacetState, np.ndarray]:
        """Strains, tractions, trial history and internal forces from the DOFs in one pass.

        The same numbers as ``e = B u``, :meth:`evaluate`, ``f = Bᵀ(A l t)`` (to rounding), in
        one loop over the facets: each facet reads its two bodies' DOFs, its frame, lever arms
        and 1/l (:class:`ratescale.discrete.kinematics.FacetGeometry`, ~200 B with its history
        and law constants) and scatters its force and moments to the two bodies. With more than
        one numba thread (and at least ``PARALLEL_MIN_FACETS`` facets) the facets are split into
        one contiguous range per thread, each with its own force vector.

        Parameters
        ----------
        u : (6n,) float
            DOFs [m, rad].
        geometry : FacetGeometry
            :func:`ratescale.discrete.kinematics.facet_geometry`.
        weight : (m,) float
            A·l of every facet [m³].
        state : FacetState
            Committed history.

        Returns
        -------
        strain, traction : (m, 3) float
        trial : FacetState
        f_int : (6n,) float
        """
        m = self.n_facets
        bodies = geometry.bodies
        if (state.omega.shape != (m,) or bodies.shape != (m, 2) or weight.shape != (m,)
                or geometry.frame.shape != (m, 3, 3)):
            raise InputError(f"facet state/kinematics do not match the law's {m} facets")
        if m and not (0 <= bodies.min() and 6 * bodies.max() + 6 <= u.size):
            # numba does not check bounds: a short u would be read (and forces written) past it
            raise InputError(f"facet bodies reach {bodies.max()} but u has {u.size} entries")
        args = (np.ascontiguousarray(u, dtype=np.float64), bodies, geometry.frame,
                geometry.arm_i, geometry.arm_j, geometry.inv_length, weight, state.e_n_max,
                state.e_t_max, state.omega, self.ft, self.Kt, self.n_t, self.E0, self.alpha,
                self.eta, self.mu, self.psi0, self.elastic_ratio)
        threads = numba.get_num_threads()
        chunks = threads if m >= PARALLEL_MIN_FACETS else 1
        strain, traction, en, et, om, f_int = _fused_kernel(*args, chunks)
        return strain, traction, FacetState(en, et, om), f_int

    def evaluate_reference(
        self, strain: np.ndarray, state: FacetState
    ) -> tuple[np.ndarray, FacetState]:
        """Same as :meth:`evaluate`, in plain numpy (the oracle the kernel is tested against)."""
        return evaluate_reference(self, self._check(strain, state), state)

    def _check(self, strain: np.ndarray, state: FacetState) -> np.ndarray:
        strain = np.ascontiguousarray(strain, dtype=np.float64)
        m = self.n_facets
        if strain.shape != (m, 3):
            raise InputError(f"facet strain has shape {strain.shape}, expected ({m}, 3)")
        if state.omega.shape != (m,):
            raise InputError(f"facet state has {state.omega.shape[0]} facets, law has {m}")
        return strain


@functools.lru_cache(maxsize=None)
def elastic_ratio(eta: float, mu: float, alpha: float, psi0: float) -> float:
    """A lower bound of f_eq/f_t over the damaging directions ψ0 ≤ ψ ≤ π/2 (Eq. 16).

    A facet whose equivalent strain and history maximum e_max both stay below this · f_t/E0
    cannot damage (χ ≤ f_eq/E0, so σ_eq = f_eq and the trial ω is ≤ 0): the kernels skip the
    law's transcendental functions for it, with bit-identical results. The minimum is taken
    on a fine grid in ψ and lowered by 1e-6 relative, more than the grid can miss for this
    smooth function (with the AlN constants it is 1, at pure tension).
    """
    psi = np.linspace(psi0, _HALF_PI, 20001)
    s, c = np.sin(psi), np.cos(psi)
    a = 0.5 * (eta * eta + mu * mu)
    g = eta * eta / (a * s + np.sqrt(a * a * s * s + eta * eta * (alpha * c * c - mu * mu * s * s)))
    return float(np.min(g)) * (1.0 - 1e-6)


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only: the law's constants are shared by every step and must not drift."""
    a.flags.writeable = False
    return a


def _f_eq(s, c, ft, eta, mu, alpha):
    """Rationalised hyperbola of Eq. (16): f_eq = ft η² / (a s + √(a² s² + η²(α c² − μ² s²)))."""
    a = 0.5 * (eta * eta + mu * mu)
    rad = a * a * s * s + eta * eta * (alpha * c * c - mu * mu * s * s)
    return ft * (eta * eta) / (a * s + np.sqrt(rad))


def evaluate_reference(
    law: FacetLaw, strain: np.ndarray, state: FacetState
) -> tuple[np.ndarray, FacetState]:
    """Numpy transcription of spec §8.C, steps 1–11 (see the module docstring).

    Parameters and returns as :meth:`FacetLaw.evaluate`.
    """
    alpha, E0, psi0 = law.alpha, law.E0, law.psi0
    e_n, e_l, e_m = strain[:, 0], strain[:, 1], strain[:, 2]
    e_t = np.sqrt(e_l * e_l + e_m * e_m)
    sqa = math.sqrt(alpha)
    eps_eq = np.sqrt(e_n * e_n + alpha * e_t * e_t)
    psi = np.arctan2(e_n, sqa * e_t)
    en_max = np.maximum(state.e_n_max, e_n)
    et_max = np.maximum(state.e_t_max, e_t)
    e_max = np.sqrt(en_max * en_max + alpha * et_max * et_max)
    active = (psi >= psi0) & (eps_eq > 0.0)
    with np.errstate(all="ignore"):  # inactive facets may give nan; they are masked below
        safe = np.where(eps_eq > 0.0, eps_eq, 1.0)
        f_eq = _f_eq(e_n / safe, sqa * e_t / safe, law.ft, law.eta, law.mu, alpha)
        chi = np.where(psi >= 0.0, e_max, eps_eq * (psi / psi0) + e_max * (1.0 - psi / psi0))
        excess = np.maximum(chi - f_eq / E0, 0.0)
        ratio = (psi - _HALF_PI) / (psi0 - _HALF_PI)
        K = -law.Kt * (1.0 - ratio**law.n_t)
        sigma_eq = f_eq * np.exp(K * excess / f_eq)
        omega_trial = 1.0 - sigma_eq / (E0 * safe)
    omega = np.where(active, np.maximum(state.omega, np.maximum(omega_trial, 0.0)), state.omega)
    traction = (1.0 - omega)[:, None] * law.stiffness[None, :] * strain
    return traction, FacetState(en_max, et_max, omega)


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _update_one(k, strain, en_old, et_old, om_old, ft, Kt, n_t, E0, alpha, eta, mu, psi0,
                lim, traction, en_new, et_new, om_new):
    """Spec §8.C for facet k, written into the output arrays (``lim``: :func:`elastic_ratio`)."""
    sqa = math.sqrt(alpha)
    e_n = strain[k, 0]
    e_l = strain[k, 1]
    e_m = strain[k, 2]
    e_t2 = e_l * e_l + e_m * e_m
    e_t = math.sqrt(e_t2)
    en_max = max(en_old[k], e_n)
    et_max = max(et_old[k], e_t)
    omega = om_old[k]
    elastic = lim * ft[k] / E0
    elastic2 = elastic * elastic
    if (e_n * e_n + alpha * e_t2 <= elastic2
            and en_max * en_max + alpha * et_max * et_max <= elastic2):
        pass  # below the damage surface in every direction: ω stays (most facets, most steps)
    else:
        omega = _damage(e_n, e_t, en_max, et_max, omega, ft[k], Kt[k], n_t[k], E0, alpha,
                        sqa, eta, mu, psi0)
    en_new[k] = en_max
    et_new[k] = et_max
    om_new[k] = omega
    secant = 1.0 - omega
    traction[k, 0] = secant * E0 * e_n
    traction[k, 1] = secant * alpha * E0 * e_l
    traction[k, 2] = secant * alpha * E0 * e_m


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _damage(e_n, e_t, en_max, et_max, omega, ft, Kt, n_t, E0, alpha, sqa, eta, mu, psi0):
    """The damage after strain (e_n, e_t) with history maxima (en_max, et_max), from ``omega``."""
    eps_eq = math.sqrt(e_n * e_n + alpha * e_t * e_t)
    # e_n > 0 means ψ > 0 exactly (atan2 of a positive ordinate), so atan2 is deferred to the
    # softening branch there; for e_n <= 0 it is needed now, for the ψ0 test and χ.
    psi = math.atan2(e_n, sqa * e_t) if e_n <= 0.0 else 1.0
    if psi >= psi0 and eps_eq > 0.0:
        e_max = math.sqrt(en_max * en_max + alpha * et_max * et_max)
        s = e_n / eps_eq
        c = sqa * e_t / eps_eq
        a = 0.5 * (eta * eta + mu * mu)
        rad = a * a * s * s + eta * eta * (alpha * c * c - mu * mu * s * s)
        f_eq = ft * (eta * eta) / (a * s + math.sqrt(rad))
        if psi >= 0.0:
            chi = e_max
        else:
            chi = eps_eq * (psi / psi0) + e_max * (1.0 - psi / psi0)
        excess = chi - f_eq / E0
        if excess > 0.0:
            # atan2 (tension side), pow and exp only on the softening branch: most facets
            # stay elastic.
            if e_n > 0.0:
                psi = math.atan2(e_n, sqa * e_t)
            ratio = (psi - _HALF_PI) / (psi0 - _HALF_PI)
            K = -Kt * (1.0 - ratio ** n_t)
            sigma_eq = f_eq * math.exp(K * excess / f_eq)
        else:
            sigma_eq = f_eq
        trial = 1.0 - sigma_eq / (E0 * eps_eq)
        if trial > omega:
            omega = trial
    return omega


@numba.njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
def _kernel(strain, en_old, et_old, om_old, ft, Kt, n_t, E0, alpha, eta, mu, psi0, lim):
    """All facets, numba-parallel over facets; same arguments and returns as the reference."""
    m = strain.shape[0]
    traction = np.empty((m, 3))
    en_new = np.empty(m)
    et_new = np.empty(m)
    om_new = np.empty(m)
    for k in numba.prange(m):
        _update_one(k, strain, en_old, et_old, om_old, ft, Kt, n_t, E0, alpha, eta, mu, psi0,
                    lim, traction, en_new, et_new, om_new)
    return traction, en_new, et_new, om_new


@numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _fused_range(start, stop, u, bodies, frame, arm_i, arm_j, inv_l, weight, en_old, et_old,
                 om_old, ft, Kt, n_t, E0, alpha, eta, mu, psi0, lim, strain, traction, en_new,
                 et_new, om_new, f_int):
    """e = B u, the law and f += Bᵀ(w t) for the facets start..stop-1.

    e = (1/l) R d with d = u_j + θ_j × r_j − u_i − θ_i × r_i; the facet passes the force
    F = (w/l) Rᵀ t to body j (moment r_j × F) and −F to body i (moment −r_i × F)."""
    d = np.empty(3)
    for k in range(start, stop):
        bi = 6 * bodies[k, 0]
        bj = 6 * bodies[k, 1]
        ri0, ri1, ri2 = arm_i[k, 0], arm_i[k, 1], arm_i[k, 2]
        rj0, rj1, rj2 = arm_j[k, 0], arm_j[k, 1], arm_j[k, 2]
        # θ × r for both bodies
        d[0] = (u[bj] + u[bj + 4] * rj2 - u[bj + 5] * rj1
                - u[bi] - u[bi + 4] * ri2 + u[bi + 5] * ri1)
        d[1] = (u[bj + 1] + u[bj + 5] * rj0 - u[bj + 3] * rj2
                - u[bi + 1] - u[bi + 5] * ri0 + u[bi + 3] * ri2)
        d[2] = (u[bj + 2] + u[bj + 3] * rj1 - u[bj + 4] * rj0
                - u[bi + 2] - u[bi + 3] * ri1 + u[bi + 4] * ri0)
        s = inv_l[k]
        for a in range(3):
            strain[k, a] = s * (frame[k, a, 0] * d[0] + frame[k, a, 1] * d[1]
                                + frame[k, a, 2] * d[2])
        _update_one(k, strain, en_old, et_old, om_old, ft, Kt, n_t, E0, alpha, eta, mu, psi0,
                    lim, traction, en_new, et_new, om_new)
        g = weight[k] * s
        t0 = g * traction[k, 0]
        t1 = g * traction[k, 1]
        t2 = g * traction[k, 2]
        F0 = frame[k, 0, 0] * t0 + frame[k, 1, 0] * t1 + frame[k, 2, 0] * t2
        F1 = frame[k, 0, 1] * t0 + frame[k, 1, 1] * t1 + frame[k, 2, 1] * t2
        F2 = frame[k, 0, 2] * t0 + frame[k, 1, 2] * t1 + frame[k, 2, 2] * t2
        f_int[bj] += F0
        f_int[bj + 1] += F1
        f_int[bj + 2] += F2
        f_int[bj + 3] += rj1 * F2 - rj2 * F1
        f_int[bj + 4] += rj2 * F0 - rj0 * F2
        f_int[bj + 5] += rj0 * F1 - rj1 * F0
        f_int[bi] -= F0
        f_int[bi + 1] -= F1
        f_int[bi + 2] -= F2
        f_int[bi + 3] -= ri1 * F2 - ri2 * F1
        f_int[bi + 4] -= ri2 * F0 - ri0 * F2
        f_int[bi + 5] -= ri0 * F1 - ri1 * F0


@numba.njit(cache=True, fastmath=False, error_model="numpy", parallel=True)
def _fused_kernel(u, bodies, frame, arm_i, arm_j, inv_l, weight, en_old, et_old, om_old, ft, Kt,
                  n_t, E0, alpha, eta, mu, psi0, lim, chunks):
    """e = B u, the law and f = Bᵀ(w t) facet by facet, in ``chunks`` contiguous ranges of
    facets (one per thread), each scattering into its own force vector (a shared one would
    race); the vectors are summed in range order, so the result depends on ``chunks`` but not
    on the scheduling. One chunk is the plain serial pass."""
    m = bodies.shape[0]
    strain = np.empty((m, 3))
    traction = np.empty((m, 3))
    en_new = np.empty(m)
    et_new = np.empty(m)
    om_new = np.empty(m)
    partial = np.zeros((chunks, u.shape[0]))
    for j in numba.prange(chunks):
        _fused_range(j * m // chunks, (j + 1) * m // chunks, u, bodies, frame, arm_i, arm_j,
                     inv_l, weight, en_old, et_old, om_old, ft, Kt, n_t, E0, alpha, eta, mu,
                     psi0, lim, strain, traction, en_new, et_new, om_new, partial[j])
    f_int = partial[0].copy()
    for j in range(1, chunks):
        f_int += partial[j]
    return strain, traction, en_new, et_new, om_new, f_int
