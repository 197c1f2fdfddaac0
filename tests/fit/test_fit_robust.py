"""Robustness of ``ratescale fit`` on large and degenerate tables.

* the cell-by-cell log-likelihood of the ML fit (``likelihood.summed_log_likelihood``) is the
  plain per-specimen sum of the closed forms;
* the few-sizes graft-point path agrees with the vectorised one;
* the bootstrap's resampling groups are those of the per-row grouping;
* no specimen broke: refused in one line (exit 2); a rate or cell without a broken specimen:
  a warning naming it;
* the progress callback is called; the row cap is one line with what to do.
"""

import math

import numpy as np
import pytest
from scipy import special

from ratescale.cli.main import main
from ratescale.errors import InputError
from ratescale.stats import calibrate as cal
from ratescale.stats import likelihood as lk
from ratescale.stats import ml_fit
from ratescale.stats.fit_options import FitOptions
from ratescale.stats.strength_table import StrengthTable

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _row_log_likelihood(s: float, broken: bool, size: float, p: lk.RateParameters, l0s: float):
    """log pdf (broken) or log survival (censored) of ONE specimen, in Python floats from the
    equations (spec §1, §8.A): chain of max(n, 1) RVEs, each grafted power tail / Gaussian."""
    sp = lk.specimen_parameters([size], p, l0s)
    links = max(float(sp.n[0]), 1.0)
    m, lpg, mu, d = float(sp.m[0]), float(sp.log_p_gr[0]), float(sp.mu[0]), float(sp.delta[0])
    log_rf, sg = float(sp.log_rf[0]), float(sp.sigma_gr[0])
    tail = not bool(sp.gaussian[0]) and s <= sg
    z = (s - mu) / d
    if tail:
        log_sf1 = math.log1p(-math.exp(lpg + m * math.log(s / sg)))
        log_p1 = math.log(m) + lpg + (m - 1.0) * math.log(s) - m * math.log(sg)
    else:
        log_sf1 = log_rf + float(special.log_ndtr(-z))
        log_p1 = log_rf - 0.5 * z * z - _LOG_SQRT_2PI - math.log(d)
    if not broken:
        return links * log_sf1
    return math.log(links) + (links - 1.0) * log_sf1 + log_p1


def _rows(rng, sizes, per, sigma):
    """Specimens of every size: strengths from 1 MPa (deep in the power tail, below every
    graft point here) to mu + 8 delta (log_ndtr's far branch), a third censored."""
    d = np.repeat(sizes, per)
    s = np.concatenate([[1e6, 20e6, sigma * 0.3], rng.uniform(0.2, 1.6, d.size - 4) * sigma,
                        [sigma + 8 * 26e6]])
    rng.shuffle(s)
    cens = rng.random(d.size) < 1 / 3
    sz, inverse = np.unique(d, return_inverse=True)
    return ml_fit._Rows(sz, inverse, s, cens)


@pytest.mark.parametrize("p, static", [
    (lk.RateParameters(50e-6, 30.0, 5e-4, 130e6, 26e6), True),       # n >= 1, tail rows
    (lk.RateParameters(120e-6, 6.0, 5e-2, 170e6, 24e6), False),      # bundles, long tail
    (lk.RateParameters(1e3, 40.0, 1e-14, 260e6, 22e6), False),       # Gaussian (no tail)
])
def test_cellwise_log_likelihood_is_the_per_specimen_sum(p, static):
    """The kernel against a loop over specimens of the closed forms, summed exactly (fsum).

    Tolerance 1e-12 relative: each of the ~600 terms (|term| < 1e3) is a few roundings of
    double precision (1e-16 relative) in either evaluation; the kernel factors the per-size
    constants out of the sums, sums in numpy's pairwise order and takes log Phi(w) as
    log(ndtr(w)) where w >= -5 (absolute error < 1e-16 per term), all rounding-sized against
    the total (~1e4 here). A specimen dropped or counted twice, or a per-size constant
    summed over the wrong count, changes it by 1e-4 relative or more."""
    rng = np.random.default_rng(5)
    sizes = np.array([40e-6, 50e-6, 100e-6, 400e-6, 2e-3])
    rows = _rows(rng, sizes, 120, p.mu)
    l0s = 50e-6
    x = np.log([p.l0, p.m, p.p_gr, p.mu, p.delta])
    ref = math.fsum(_row_log_likelihood(float(s), not c, float(d), p, p.l0 if static else l0s)
                    for s, c, d in zip(rows.strength, rows.censored, rows.size_per_row))
    got = -ml_fit._nll(x, rows, static, None if static else l0s, "ceil")
    assert got == pytest.approx(ref, rel=1e-12, abs=0)
    # and the per-row vectorised function the fit used before (log pdf and log sf arrays)
    per_row = ml_fit.log_likelihood(x, rows, static, None if static else l0s, "ceil")
    assert got == pytest.approx(math.fsum(per_row), rel=1e-12, abs=0)
    if p.p_gr > 1e-12:
        sp = lk.specimen_parameters(sizes, p, p.l0 if static else l0s)
        assert (rows.strength <= np.nanmax(sp.sigma_gr)).any()       # tail rows present


def test_a_specimen_of_probability_zero_still_rejects_the_parameters():
    """A non-positive strength goes through the per-row path (pdf 0: 1e300, as before)."""
    rows = ml_fit._Rows(np.array([1e-4]), np.zeros(3, int), np.array([0.0, 1e8, 1.2e8]),
                        np.zeros(3, bool))
    assert rows.cells is None
    x = np.log([50e-6, 30.0, 5e-4, 130e6, 26e6])
    assert ml_fit._nll(x, rows, True, None, "ceil") == 1e300


def test_few_sizes_graft_point_agrees_with_the_vectorised_loop(monkeypatch):
    """Python-float path (up to 16 parameter sets) against the array loop over parameters a
    fit can reach (P_gr <= 0.2). Both converge quadratically to the root of the same
    equation in u = log(sigma_gr/delta), so sigma_gr agrees to rounding (1e-12 relative:
    |u| reaches ~30 and g' ~1e3); log r_f = log(1 - P_gr) - log Phi(-z_gr) moves by
    lambda(z_gr) e^u (up to ~1e3) per unit u, hence 1e-10 absolute. The Gaussian flags are
    identical."""
    rng = np.random.default_rng(2)
    k = 2000
    m = np.exp(rng.uniform(np.log(0.5), np.log(5000), k))
    lpg = -np.exp(rng.uniform(np.log(1.6), np.log(3000), k))
    mu = np.exp(rng.uniform(np.log(1e7), np.log(1e9), k))
    d = mu * np.exp(rng.uniform(np.log(1e-3), np.log(2), k))
    fast = [lk.graft_point(m[i:i + 4], lpg[i:i + 4], mu[i:i + 4], d[i:i + 4])
            for i in range(0, k, 4)]
    monkeypatch.setattr(lk, "_SCALAR_GRAFT", -1)
    slow = lk.graft_point(m, lpg, mu, d)
    sg, rf, gauss = (np.concatenate([f[j] for f in fast]) for j in range(3))
    np.testing.assert_array_equal(gauss, slow[2])
    assert 0 < gauss.sum() < k
    np.testing.assert_allclose(sg[~gauss], slow[0][~gauss], rtol=1e-12)
    np.testing.assert_allclose(rf, slow[1], rtol=0, atol=1e-10)


def test_bootstrap_groups_are_the_per_row_grouping():
    rng = np.random.default_rng(0)
    d = rng.choice([50e-6, 100e-6, 200e-6], 300)
    r = rng.choice([1.0, 1e4], 300)
    t = StrengthTable.from_arrays(d, r, rng.uniform(1e8, 2e8, 300))
    groups = {}
    for i in range(len(t)):
        groups.setdefault((t.size_m[i], t.rate_per_s[i]), []).append(i)
    got = ml_fit._cell_rows(t)
    assert len(got) == len(groups)
    for a, b in zip(got, groups.values()):
        np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------------------------
# Censored-only data, progress, the cap: through the command line
# --------------------------------------------------------------------------------------------
def _csv(path, censored_rates=(), censored_cells=(), per=8):
    rng = np.random.default_rng(1)
    lines = ["size_um,rate_per_s,strength_MPa,censored"]
    for rate in (1, 1e4):
        for d in (50, 100, 200):
            for _ in range(per):
                c = rate in censored_rates or (d, rate) in censored_cells
                lines.append(f"{d},{rate:g},{rng.normal(120, 15) * (d / 50) ** -0.1:.3f},"
                             f"{int(c)}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_all_censored_table_is_refused_in_one_line(tmp_path, capsys):
    data = _csv(tmp_path / "runouts.csv", censored_rates=(1, 1e4))
    out = tmp_path / "m.json"
    assert main(["fit", str(data), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ratescale: error: ") and len(err.strip().splitlines()) == 1, err
    assert "no specimen broke" in err and "do not identify" in err
    assert not out.exists()
    t = StrengthTable.from_arrays([1e-4, 2e-4], [1, 1], [1e8, 1e8], censored=[1, 1])
    with pytest.raises(InputError, match="all 2 specimens are censored"):
        cal.fit_table(t)


def test_a_rate_without_a_broken_specimen_is_named(tmp_path, capsys):
    data = _csv(tmp_path / "lab.csv", censored_rates=(1e4,), censored_cells=((200, 1),))
    out = tmp_path / "m.json"
    assert main(["fit", str(data), "--out", str(out), "--structure", "paper", "--no-ml"]) == 0
    cap = capsys.readouterr()
    warnings = [line for line in cap.err.splitlines() if line.startswith("warning: ")]
    assert len(warnings) == 2, cap.err
    assert "no specimen broke at 10000/s (all 24 censored)" in warnings[1]
    assert "no specimen broke at 1/s, D = 200 um (all 8 censored)" in warnings[0]
    # and in the report printed with the result ("What the data do not determine")
    assert "no specimen broke at 10000/s" in cap.out


def test_progress_callback_is_called_for_every_stage():
    rng = np.random.default_rng(3)
    d = np.repeat([50e-6, 100e-6, 200e-6], 12)
    t = StrengthTable.from_arrays(d, np.ones(d.size), rng.normal(1.2e8, 1.5e7, d.size))
    calls = []
    cal.fit_table(t, FitOptions(bootstrap=3), rng=np.random.default_rng(0),
                  progress=lambda *a: calls.append(a))
    stages = list(dict.fromkeys(c[0] for c in calls))
    assert stages == ["mean-curve fit", "maximum likelihood", "bootstrap"]
    for stage in stages:
        done = [c[1] for c in calls if c[0] == stage]
        total = {c[2] for c in calls if c[0] == stage}
        assert done[0] == 0 and done == sorted(done) and len(total) == 1
        assert done[-1] == total.pop()
    assert [c[1] for c in calls if c[0] == "bootstrap"] == [0, 1, 2, 3]
    calls.clear()
    cal.fit_table(t, FitOptions(bootstrap=0, covariance_draws=4),
                  rng=np.random.default_rng(0), progress=lambda *a: calls.append(a))
    assert calls[-1][0] == "observed information" and calls[-1][1] == calls[-1][2]


def test_row_cap_says_what_to_do(tmp_path, capsys, monkeypatch):
    data = _csv(tmp_path / "lab.csv")
    monkeypatch.setattr(ml_fit, "MAX_ML_ROWS", 40)
    out = tmp_path / "m.json"
    assert main(["fit", str(data), "--out", str(out), "--structure", "paper"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "48 specimens" in err and "at most 40" in err and "--no-ml" in err
    assert not out.exists()
    assert main(["fit", str(data), "--out", str(out), "--structure", "paper", "--no-ml"]) == 0
    assert out.exists()


def test_help_states_the_cap_and_the_time(capsys):
    assert main(["fit", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"{ml_fit.MAX_ML_ROWS:,}".replace(",", " ") in text
    assert "per 10^5 specimens" in text


def test_cli_progress_lines_past_two_seconds(tmp_path, capsys, monkeypatch):
    """The command passes its callback down: with a clock that advances 3 s per reading,
    stderr (not a terminal here) gets '[  t s] stage done/total' lines, ending at total."""
    import itertools
    import re
    import time

    data = _csv(tmp_path / "lab.csv")
    clock = itertools.count(0.0, 3.0)
    monkeypatch.setattr(time, "perf_counter", lambda: next(clock))
    assert main(["fit", str(data), "--out", str(tmp_path / "m.json"), "--structure", "paper",
                 "--bootstrap", "2",
                 "--no-widen"]) == 0
    lines = capsys.readouterr().err.splitlines()
    got = [re.fullmatch(r"\[ *[\d.]+ s\] (.+) (\d+)/(\d+)", line) for line in lines]
    assert all(got), lines
    assert [g[1] for g in got if g[2] == g[3]] == ["mean-curve fit", "maximum likelihood",
                                                    "bootstrap"]
