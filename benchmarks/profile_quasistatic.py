"""Where a quasi-static (1/s) run spends its wall time, before and after the peak.

Runs ``simulate_realization(size=D, strain_rate=1.0, seed=1)`` (default ``SolverOptions``, one
thread: OMP/MKL/OPENBLAS/NUMBA_NUM_THREADS=1 set before numpy is imported) with timing wrappers
monkeypatched around the solver's methods; the numerics are untouched (``--check`` runs the
first size once unpatched too and compares σ_N bit for bit). Each wrapper times its call
exclusive of the wrapped calls inside it, so the categories add up:

* ``factorisation``: ``counted_factorize`` of the Newmark factor (assembly of K_eff included);
* ``lowest_mode``: the inverse iterations for ω₁ after each Newmark factorisation;
* ``solve``: ``Newmark._direction`` (one solve with the stored factor per iteration);
* ``iteration``: the rest of ``Newmark.step`` (force passes, residuals, Anderson);
* ``explicit``: ``CentralDifference.step`` (the handed-over sub-steps);
* ``separation`` / ``separation_factor``: ``SeparationBound.stresses`` and its factorisation;
* ``setup``: ``simulate._start`` (network, ω_max by Lanczos, bounds);
* ``other``: the rest of ``simulate`` (observations, stop rules, step control).

Every accepted step (sub-steps included) snapshots the running totals with its time; after the
run the split is taken at the Result's peak (``peak_index``): pre-peak is everything up to and
including the accepted step that reached the peak, post-peak the rest.

    python benchmarks/profile_quasistatic.py [--sizes 200,400,800] [--check] [--note TEXT]

Results go to ``benchmarks/results/quasistatic_split_<UTC date>.json`` (one entry per size; a
rerun of a size replaces it).
"""

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import datetime  # noqa: E402
import functools  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402

import numpy as np  # noqa: E402

from _common import RESULTS, provenance, save_run  # noqa: E402

CATEGORIES = ("setup", "factorisation", "lowest_mode", "solve", "iteration", "explicit",
              "separation", "separation_factor")


class Profile:
    """Exclusive wall time and call counts per category, and a per-step trace of the totals."""

    def __init__(self):
        self.seconds = defaultdict(float)
        self.calls = defaultdict(int)
        self._stack = []
        self.trace = []  # (t, wall since start, seconds tuple, calls tuple)
        self.start = self.end = None

    def wrap(self, category, fn):
        @functools.wraps(fn)
        def timed(*args, **kwargs):
            self._stack.append(0.0)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - t0
                inner = self._stack.pop()
                self.seconds[category] += elapsed - inner
                self.calls[category] += 1
                if self._stack:
                    self._stack[-1] += elapsed
        return timed

    def snapshot(self, t):
        self.trace.append((t, time.perf_counter() - self.start,
                           tuple(self.seconds[c] for c in CATEGORIES),
                           tuple(self.calls[c] for c in CATEGORIES)))


def install(profile: Profile) -> None:
    """Monkeypatch the timing wrappers (timing only: arguments and results pass through)."""
    from ratescale.discrete import bounds, explicit, newmark, simulate, stopping

    newmark.counted_factorize = profile.wrap("factorisation", newmark.counted_factorize)
    bounds.counted_factorize = profile.wrap("separation_factor", bounds.counted_factorize)
    sf = newmark.StoredFactor
    sf._update_lowest_mode = profile.wrap("lowest_mode", sf._update_lowest_mode)
    nm = newmark.Newmark
    nm._direction = profile.wrap("solve", nm._direction)
    nm.step = profile.wrap("iteration", nm.step)
    cd = explicit.CentralDifference
    cd.step = profile.wrap("explicit", cd.step)
    sb = bounds.SeparationBound
    sb.stresses = profile.wrap("separation", sb.stresses)
    simulate._start = profile.wrap("setup", simulate._start)

    observe = stopping.Stopping.observe

    def observed(self, state, sigma, strain):
        observe(self, state, sigma, strain)
        profile.snapshot(state.t)
    stopping.Stopping.observe = observed

    inner = simulate._simulate

    def whole(*args, **kwargs):
        profile.start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            profile.end = time.perf_counter()
    simulate._simulate = whole


def run(D_um: float):
    from ratescale.discrete.realization import simulate_realization
    return simulate_realization(size=D_um * 1e-6, strain_rate=1.0, seed=1)


def split(profile: Profile, result) -> dict:
    """Totals before and after the peak (pre-peak: up to the accepted step that reached it)."""
    t_peak = float(result.curve_data["time_s"][result.peak_index])
    times = np.array([row[0] for row in profile.trace])
    k = int(np.argmin(np.abs(times - t_peak)))
    total_wall = profile.end - profile.start
    final_s = tuple(profile.seconds[c] for c in CATEGORIES)
    final_n = tuple(profile.calls[c] for c in CATEGORIES)
    _, wall_k, sec_k, n_k = profile.trace[k]
    phases = {}
    for name, wall, sec, n, steps in (
            ("pre_peak", wall_k, sec_k, n_k, k + 1),
            ("post_peak", total_wall - wall_k, np.subtract(final_s, sec_k),
             np.subtract(final_n, n_k), len(profile.trace) - k - 1)):
        seconds = {c: float(s) for c, s in zip(CATEGORIES, sec)}
        seconds["other"] = float(wall - sum(sec))
        phases[name] = dict(wall_s=float(wall), accepted_steps=int(steps), seconds=seconds,
                            calls={c: int(x) for c, x in zip(CATEGORIES, n)})
    return dict(t_peak_s=t_peak, peak_trace_index=k, peak_time_match_s=float(times[k] - t_peak),
                simulate_wall_s=float(total_wall), phases=phases)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="200,400,800", help="D in µm, comma separated")
    ap.add_argument("--check", action="store_true",
                    help="also run the first size unpatched and compare σ_N bit for bit")
    ap.add_argument("--note", default="")
    args = ap.parse_args()
    sizes = [float(s) for s in args.sizes.split(",")]
    date = datetime.datetime.now(datetime.timezone.utc).date().isoformat()
    path = RESULTS / f"quasistatic_split_{date}.json"
    check = None
    if args.check:
        t0 = time.perf_counter()
        plain = run(sizes[0])
        check = dict(size_um=sizes[0], unpatched_sigma_n_pa=plain.nominal_strength,
                     unpatched_wall_s=time.perf_counter() - t0)
        print(f"unpatched {sizes[0]:g} µm: σ_N = {plain.nominal_strength!r} Pa", flush=True)
    profile = Profile()
    install(profile)
    for D in sizes:
        profile.__init__()
        result = run(D)
        info = result.info
        entry = dict(size_um=D, sigma_n_pa=result.nominal_strength, note=args.note,
                     **provenance(),
                     info={k: info[k] for k in ("n_bodies", "n_facets", "steps", "iterations",
                                                "solves", "factorizations", "factor_s",
                                                "explicit_steps", "cuts", "rejections",
                                                "stop_reason", "wall_s", "backend")},
                     **split(profile, result))
        if check is not None and check["size_um"] == D:
            check["patched_sigma_n_pa"] = result.nominal_strength
            check["bit_identical"] = bool(result.nominal_strength == check["unpatched_sigma_n_pa"])
            entry["sigma_check"] = check
            print(f"patched   {D:g} µm: σ_N = {result.nominal_strength!r} Pa, "
                  f"identical: {check['bit_identical']}", flush=True)
        save_run(path, "benchmarks/profile_quasistatic.py", entry, indent=2)
        print(f"{D:g} µm: wall {entry['simulate_wall_s']:.1f} s, peak at step "
              f"{entry['peak_trace_index'] + 1} of {len(profile.trace)}", flush=True)
        for phase, p in entry["phases"].items():
            print(f"  {phase:9s} {p['wall_s']:8.1f} s  steps {p['accepted_steps']:6d}  "
                  + "  ".join(f"{c}={s:.1f}s/{p['calls'].get(c, '')}"
                              for c, s in p["seconds"].items()), flush=True)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
