"""Task seeds that depend only on the root seed and the task's coordinates.

A task is the realization ``k`` of the cell (size index ``i``, rate index ``j``). Its entropy is
``numpy.random.SeedSequence(root_seed, spawn_key=(i, j, k))``: NumPy's SeedSequence hashes the
spawn key into the state, so distinct coordinates give statistically independent streams and the
result never depends on the order of execution, the number of workers or a resumption.
"""

from __future__ import annotations

import numpy as np

from ratescale.errors import InputError


def task_seed_sequence(root_seed: int, size_index: int, rate_index: int,
                       realization: int) -> np.random.SeedSequence:
    """The SeedSequence of task ``(size_index, rate_index, realization)`` under ``root_seed``."""
    for name, value in (("root_seed", root_seed), ("size_index", size_index),
                        ("rate_index", rate_index), ("realization", realization)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise InputError(f"{name} = {value!r} must be a non-negative integer")
    return np.random.SeedSequence(int(root_seed),
                                  spawn_key=(int(size_index), int(rate_index), int(realization)))


def task_seed(root_seed: int, size_index: int, rate_index: int, realization: int) -> int:
    """A 63-bit integer seed for task ``(size_index, rate_index, realization)``.

    The integer (not the SeedSequence) is what the solver receives and what the store keeps:
    it fits an int64 column and ``numpy.random.default_rng(seed)`` reproduces the stream.
    """
    state = task_seed_sequence(root_seed, size_index, rate_index, realization).generate_state(
        1, dtype=np.uint64)
    return int(state[0] >> np.uint64(1))
