"""`benchmarks/bench_law.py` times the raw facet-law kernel: it must call it as the law does."""

from __future__ import annotations

import importlib.util
import pathlib

import numpy as np

BENCH = pathlib.Path(__file__).resolve().parents[2] / "benchmarks" / "bench_law.py"


def _bench_module():
    import sys

    sys.path.insert(0, str(BENCH.parent))      # for its `_common` import
    spec = importlib.util.spec_from_file_location("bench_law", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_benchmarked_kernel_gives_the_laws_tractions():
    bench = _bench_module()
    rng = np.random.default_rng(3)
    for mix in ("elastic", "mixed", "softening"):
        law, strain, state = bench._inputs(mix, 50, rng)
        traction, en, et, om = bench._parallel(law, strain, state)
        expected, trial = law.evaluate(strain, state)
        # The same compiled kernel on the same inputs: equal to the last bit.
        np.testing.assert_array_equal(traction, expected)
        np.testing.assert_array_equal(om, trial.omega)
