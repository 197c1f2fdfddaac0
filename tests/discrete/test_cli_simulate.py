"""`ratescale simulate` end to end, and the result file round trip."""

import json

import numpy as np
import pytest

from ratescale.cli.main import main


def test_simulate_json_and_out(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["simulate", "--size", "40um", "--rate", "1e4", "--seed", "3", "--json",
               "--out", str(out)])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("nominal_strength_pa", "strain_at_peak", "initial_modulus_pa", "n_bodies",
                "n_facets", "steps", "wall_s", "energy_error"):
        assert key in summary
    for name in ("curve.csv", "stress_strain.png", "damage_midplane.png", "facets.vtu",
                 "result.npz"):
        assert (out / name).stat().st_size > 0, name
    from ratescale.report.result_file import load_result

    back = load_result(out / "result.npz")
    assert back.nominal_strength == summary["nominal_strength_pa"]
    csv = np.loadtxt(out / "curve.csv", delimiter=",", skiprows=1)
    assert csv.shape[0] == summary["steps"] + 1
    assert np.max(csv[:, 2]) == pytest.approx(summary["nominal_strength_pa"], rel=1e-9)


def test_simulate_bad_rate_is_one_line_exit_2(capsys):
    rc = main(["simulate", "--size", "40um", "--rate", "0"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "strain rate" in err[0]


def test_simulate_threads(capsys):
    rc = main(["simulate", "--size", "40um", "--rate", "1e4", "--threads", "0"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--threads" in err[0]
    # Two threads: the same run (with more facets than PARALLEL_MIN_FACETS the facet pass is
    # split into two ranges and the forces differ from one thread's by rounding only).
    results = []
    for threads in ("1", "2"):
        assert main(["simulate", "--size", "40um", "--rate", "1e4", "--seed", "3", "--json",
                     "--threads", threads]) == 0
        results.append(json.loads(capsys.readouterr().out))
    assert results[1]["nominal_strength_pa"] == pytest.approx(
        results[0]["nominal_strength_pa"], rel=1e-6)


def test_load_result_rejects_other_files(tmp_path):
    from ratescale.errors import ModelFileError
    from ratescale.report.result_file import load_result

    bad = tmp_path / "x.npz"
    np.savez(bad, a=np.zeros(2))
    with pytest.raises(ModelFileError, match="not a ratescale result"):
        load_result(bad)


def test_simulate_text_check_dt(capsys):
    # The Δt-halving check and the stop line come from the solver's own functions
    # (stepping.halved_time_step / time_step_change, stopping.describe).
    from ratescale.discrete.options import SolverOptions
    from ratescale.discrete.realization import simulate_realization
    from ratescale.discrete.stepping import time_step_change

    rc = main(["simulate", "--size", "40um", "--rate", "1e4", "--seed", "3", "--check-dt"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "stopped                softened: σ_a < 0.5 max and ε_a > 1.2 ε(max)" in out
    first = simulate_realization(size=40e-6, strain_rate=1e4, seed=3)
    half = simulate_realization(size=40e-6, strain_rate=1e4, seed=3,
                                options=SolverOptions(dt_scale=0.5))
    assert (f"σ_N with Δt/2          {half.nominal_strength / 1e6:.2f} MPa (change "
            f"{100 * time_step_change(first, half):.2f} %)") in out
