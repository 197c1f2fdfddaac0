"""Facet material parameters of the discrete model and the material TOML file.

A :class:`Material` holds the *mean* facet parameters of ``docs/equations.md`` §7 (SI units);
the random field ``h`` of §4 scales strengths and energies per facet later, in
:class:`ratescale.discrete.law.FacetLaw`.

The file format is a flat TOML table with exactly the keys of :data:`MATERIAL_KEYS` (plain
numbers in SI units). A file may instead hold them in a ``[material]`` table, so that a campaign
file's table can be copied verbatim. The packaged defaults are ``ratescale/data/aln.toml``.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from importlib import resources

from ratescale.errors import InputError, ModelFileError

#: Keys of a material mapping / file, with their unit and meaning (for messages and docs).
MATERIAL_KEYS: dict[str, str] = {
    "E0": "Pa, normal facet modulus",
    "alpha": "-, shear-to-normal stiffness ratio",
    "ft": "Pa, mean tensile strength",
    "fs": "Pa, mean shear strength",
    "Gt": "J/m^2, mean tensile fracture energy",
    "Gs": "J/m^2, mean shear fracture energy",
    "mu": "-, asymptotic friction of the strength hyperbola",
    "zeta": "-, psi0 = -arctan(zeta*sqrt(alpha))",
    "density": "kg/m^3, mass density",
}


@dataclass(frozen=True)
class Material:
    """Mean facet material parameters (spec §3, §7, §8.C), SI units.

    Attributes
    ----------
    E0 : float
        Normal facet modulus [Pa].
    alpha : float
        Ratio of tangential to normal facet stiffness [-], ``0 < alpha <= 1``.
    ft, fs : float
        Mean tensile and shear strengths f̄t, f̄s [Pa]; ``fs > mu * ft``.
    Gt, Gs : float
        Mean tensile and shear fracture energies Ḡt, Ḡs [J/m^2].
    mu : float
        Asymptotic friction coefficient of the hyperbola of Eq. (16) [-], ``mu >= 0``.
    zeta : float
        Parameter of the compression limit ψ0 = −arctan(ζ√α) [-], ``0 < zeta`` and
        ``zeta * mu < 1`` (ψ0 must lie above the hyperbola asymptote −arctan(√α/μ)).
    density : float
        Mass density ρ [kg/m^3].

    Raises
    ------
    InputError
        If any value is not a finite number inside its allowed range; the message names it.
    """

    E0: float
    alpha: float
    ft: float
    fs: float
    Gt: float
    Gs: float
    mu: float
    zeta: float
    density: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            # bool is an int subclass: `alpha = true` in a TOML is a typo, not 1.0.
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(
                    f"material parameter {f.name} = {value!r} must be a number "
                    f"({MATERIAL_KEYS[f.name]})"
                )
            value = float(value)
            if not math.isfinite(value):
                raise InputError(f"material parameter {f.name} = {value!r} must be finite")
            object.__setattr__(self, f.name, value)
        for name in ("E0", "alpha", "ft", "fs", "Gt", "Gs", "zeta", "density"):
            if getattr(self, name) <= 0:
                raise InputError(
                    f"material parameter {name} = {getattr(self, name)!r} must be > 0 "
                    f"({MATERIAL_KEYS[name]})"
                )
        if self.alpha > 1:
            raise InputError(f"material parameter alpha = {self.alpha!r} must be in (0, 1]")
        if self.mu < 0:
            raise InputError(f"material parameter mu = {self.mu!r} must be >= 0")
        if self.fs <= self.mu * self.ft:
            # Below this the hyperbola of Eq. (16) no longer passes through (ft, 0).
            raise InputError(
                f"material parameters fs = {self.fs!r} Pa and mu = {self.mu!r}: fs must exceed "
                f"mu*ft = {self.mu * self.ft!r} Pa"
            )
        if self.zeta * self.mu >= 1:
            raise InputError(
                f"material parameter zeta = {self.zeta!r} must be below 1/mu = "
                f"{1 / self.mu if self.mu else math.inf!r} (psi0 beyond the hyperbola asymptote)"
            )

    @classmethod
    def aln(cls) -> Material:
        """The AlN parameters of the paper (spec §7); the same as the packaged ``aln.toml``."""
        return cls(
            E0=530e9, alpha=0.17, ft=150e6, fs=450e6, Gt=2.0, Gs=32.0, mu=0.2, zeta=0.95,
            density=3260.0,
        )

    @classmethod
    def from_mapping(cls, mapping: Mapping, base: Material | None = None) -> Material:
        """Build a material from a ``{key: number}`` mapping.

        Parameters
        ----------
        mapping : Mapping
            Keys from :data:`MATERIAL_KEYS`, values in SI units.
        base : Material, optional
            If given, ``mapping`` overrides these values and may omit keys
            (``from_mapping({"ft": 200e6}, base=Material.aln())``). Without it every key is
            required.

        Raises
        ------
        InputError
            On an unknown key, a missing key (without ``base``) or a value out of range; the
            message names the keys and lists the allowed ones.
        """
        if not isinstance(mapping, Mapping):
            raise InputError(
                f"material must be a table of parameters, got {type(mapping).__name__}"
            )
        unknown = sorted(str(k) for k in mapping if k not in MATERIAL_KEYS)
        if unknown:
            raise InputError(
                f"unknown material key(s) {', '.join(unknown)}; allowed: {', '.join(MATERIAL_KEYS)}"
            )
        if base is None:
            missing = [k for k in MATERIAL_KEYS if k not in mapping]
            if missing:
                raise InputError(
                    f"missing material key(s) {', '.join(missing)} "
                    f"(required: {', '.join(MATERIAL_KEYS)})"
                )
            return cls(**{k: mapping[k] for k in MATERIAL_KEYS})
        return replace(base, **dict(mapping))

    def to_mapping(self) -> dict[str, float]:
        """The parameters as a plain ``{key: float}`` dict (inverse of :meth:`from_mapping`)."""
        return {k: getattr(self, k) for k in MATERIAL_KEYS}

    @property
    def tensile_length(self) -> float:
        """l_t = E0 Ḡt / f̄t² [m] (Eq. 19)."""
        return self.E0 * self.Gt / self.ft**2

    @property
    def shear_length(self) -> float:
        """l_s = E0 Ḡs / f̄s² [m] (Eq. 19)."""
        return self.E0 * self.Gs / self.fs**2

    @property
    def max_facet_length(self) -> float:
        """Longest facet length without snap-back, min(2 l_t, 2 α l_s) [m] (spec §8.C.6)."""
        return min(2 * self.tensile_length, 2 * self.alpha * self.shear_length)


def load_material(path: str | os.PathLike) -> Material:
    """Read a material TOML file (every key of :data:`MATERIAL_KEYS` required).

    Parameters
    ----------
    path : str or path-like
        A TOML file with the keys at top level or inside a ``[material]`` table.

    Raises
    ------
    ModelFileError
        If the file cannot be read, is not TOML, or has unknown, missing or bad values; the
        message names the file and the offending key.
    """
    where = f"material file {os.fspath(path)!r}"
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as exc:
        raise ModelFileError(f"{where}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"{where} is not valid TOML: {exc}") from None
    except RecursionError:  # tomllib parses nested arrays recursively
        raise ModelFileError(f"{where} nests its values too deeply to be read") from None
    if set(data) == {"material"} and isinstance(data["material"], Mapping):
        data = data["material"]
    try:
        return Material.from_mapping(data)
    except InputError as exc:
        raise ModelFileError(f"{where}: {exc}") from None


def default_material() -> Material:
    """The packaged default material, read from ``ratescale/data/aln.toml`` (AlN)."""
    with resources.as_file(resources.files("ratescale") / "data" / "aln.toml") as path:
        return load_material(path)
