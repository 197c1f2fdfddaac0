"""The data of a calibration: one row per specimen, from a campaign store or a table of results.

:class:`StrengthTable` holds the specimens (size, rate, strength, censoring); a campaign store
gives one through :func:`table_from_store` and a CSV table of laboratory results through
:func:`ratescale.stats.strength_csv.read_strength_csv`; the fits do not care which.
:func:`summarise` groups it per (rate, size) cell and :func:`data_summary` states its counts
and ranges for the fit record. SI units (m, 1/s, Pa).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ratescale.errors import InputError


@dataclass(frozen=True)
class StrengthTable:
    """One row per specimen: a finished realization of a campaign or a tested specimen.

    A campaign store (:func:`table_from_store`) and a table of measured strengths
    (:func:`ratescale.stats.strength_csv.read_strength_csv`) both give one; the fit does not
    care which.

    Attributes
    ----------
    size_m : ndarray, shape (k,)
        Specimen size D (m): the side of a square specimen with the loaded area A (a
        specimen of width D and length L enters as sqrt(D L); the model depends on A only).
    rate_per_s : ndarray, shape (k,)
        Applied strain rate (1/s).
    strength_pa : ndarray, shape (k,)
        Nominal strength sigma_N (Pa); for a censored specimen the highest stress it carried.
    censored : ndarray of bool, shape (k,)
        True where the specimen did not break: its strength is only known to exceed
        ``strength_pa`` (right-censored). All False unless given.
    series : ndarray of str, shape (k,), optional
        Label of the test series of each row (provenance only).
    thickness_m : ndarray, shape (k,), optional
        Out-of-plane thickness (m); the two-dimensional model has none (provenance only).
    notes : tuple of str
        What the source said about the rows (e.g. columns it ignored).
    """

    size_m: np.ndarray
    rate_per_s: np.ndarray
    strength_pa: np.ndarray
    censored: np.ndarray | None = None
    series: np.ndarray | None = None
    thickness_m: np.ndarray | None = None
    notes: tuple = ()

    def __post_init__(self):
        cens = (np.zeros(np.shape(self.size_m), dtype=bool) if self.censored is None
                else np.asarray(self.censored, dtype=bool).ravel())
        object.__setattr__(self, "censored", cens)

    @classmethod
    def from_arrays(cls, size_m, rate_per_s, strength_pa, censored=None, series=None,
                    thickness_m=None, notes=()) -> "StrengthTable":
        """Validate and build; rows with a non-finite strength are rejected with a message."""
        arrays = [np.asarray(a, dtype=float).ravel() for a in (size_m, rate_per_s, strength_pa)]
        optional = {"censored": None if censored is None else np.asarray(censored, bool).ravel(),
                    "series": None if series is None else np.asarray(series, dtype=str).ravel(),
                    "thickness": None if thickness_m is None
                    else np.asarray(thickness_m, dtype=float).ravel()}
        sizes = [a.size for a in arrays] + [a.size for a in optional.values() if a is not None]
        if len(set(sizes)) > 1:
            raise InputError("size, rate and strength columns (and censored, series, thickness "
                             f"where given) must have the same length, got {sizes}")
        for name, a in zip(("size", "strain rate", "nominal strength"), arrays):
            bad = ~np.isfinite(a) | (a <= 0)
            if bad.any():
                raise InputError(f"{int(bad.sum())} rows have a non-positive or non-finite "
                                 f"{name} (first: {a[bad][0]!r}); all must be positive")
        return cls(*arrays, censored=optional["censored"], series=optional["series"],
                   thickness_m=optional["thickness"], notes=tuple(notes))

    def __len__(self) -> int:
        return int(self.size_m.size)

    def subset(self, index) -> "StrengthTable":
        """The rows selected by a boolean mask or an index array (repeats allowed)."""
        pick = lambda a: None if a is None else a[index]  # noqa: E731
        return StrengthTable(self.size_m[index], self.rate_per_s[index], self.strength_pa[index],
                             censored=self.censored[index], series=pick(self.series),
                             thickness_m=pick(self.thickness_m), notes=self.notes)


@dataclass(frozen=True)
class CellSummary:
    """Per (rate, size) statistics; arrays of shape (R, S), NaN where a cell has no data.

    ``count`` is an int array; ``se`` is the standard error of the mean, std / sqrt(count).
    """

    sizes: np.ndarray
    rates: np.ndarray
    count: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    se: np.ndarray


def summarise(table: StrengthTable) -> CellSummary:
    """Group the table by (rate, size): count, mean, sample std (ddof=1) and standard error."""
    sizes = np.unique(table.size_m)
    rates = np.unique(table.rate_per_s)
    shape = (rates.size, sizes.size)
    count = np.zeros(shape, dtype=int)
    mean = np.full(shape, np.nan)
    std = np.full(shape, np.nan)
    i_r = np.searchsorted(rates, table.rate_per_s)
    i_s = np.searchsorted(sizes, table.size_m)
    for r in range(rates.size):
        for s in range(sizes.size):
            x = table.strength_pa[(i_r == r) & (i_s == s)]
            count[r, s] = x.size
            if x.size:
                mean[r, s] = x.mean()
            if x.size > 1:
                std[r, s] = x.std(ddof=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        se = std / np.sqrt(count)
    return CellSummary(sizes=sizes, rates=rates, count=count, mean=mean, std=std, se=se)


def table_from_store(store) -> StrengthTable:
    """Read the finished realizations of a campaign store (``ratescale.campaign.store``)."""
    t = store.table()
    if len(t.get("size_m", ())) == 0 or "nominal_strength_pa" not in t:
        raise InputError("the store has no finished realizations with a nominal strength: "
                         "nothing to fit yet; run the campaign first (ratescale campaign run)")
    if "status" in t:
        status = np.asarray(t["status"]).astype(str)
        keep = np.isin(status, ("ok", "done", "finished", "success"))
    else:
        keep = np.ones(len(t["size_m"]), dtype=bool)
    strength = np.asarray(t["nominal_strength_pa"], dtype=float)
    keep &= np.isfinite(strength)
    if not keep.any():
        raise InputError("the store has no finished realizations with a nominal strength: "
                         "nothing to fit yet; run the campaign first (ratescale campaign run)")
    return StrengthTable.from_arrays(np.asarray(t["size_m"], dtype=float)[keep],
                                     np.asarray(t["rate_per_s"], dtype=float)[keep],
                                     strength[keep])


def data_summary(table: StrengthTable) -> dict:
    """Counts and ranges of the data, for the fit record (JSON-able)."""
    out = {"specimens": len(table), "censored": int(table.censored.sum()),
           "sizes_m": [float(v) for v in np.unique(table.size_m)],
           "rates_per_s": [float(v) for v in np.unique(table.rate_per_s)]}
    if table.series is not None:
        labels, counts = np.unique(table.series, return_counts=True)
        out["series"] = {str(k): int(c) for k, c in zip(labels, counts)}
    if table.thickness_m is not None:
        out["thickness_m"] = [float(table.thickness_m.min()), float(table.thickness_m.max())]
    return out
