"""Model documents shared by the statistics tests."""

# The example model file of the model-format documentation, verbatim.
FORMAT_EXAMPLE_DOC = {
    "format": "ratescale-model/1",
    "static_rve": {"l0": 2.0e-5, "m": 30, "p_gr": 5e-4, "mu": 1.3e8, "delta": 2.6e7},
    "rate_functions": {"rate": [1, 1e4, 1e5], "l0": [2e-5, 3e-5, 1e3],
                       "f": [1, 1.2, 1.5], "g": [1, 0.5, 0.1], "p": [1, 1.3, 1.8],
                       "q": [1, 0.95, 0.9]},
    "options": {"bundle_count": "ceil", "tail": "power"},
}
