"""Task seeds depend on the root seed and the coordinates only."""

from __future__ import annotations

import numpy as np
import pytest

from ratescale.campaign.seeds import task_seed, task_seed_sequence
from ratescale.campaign.tasks import make_tasks
from ratescale.errors import InputError

from campaign_helpers import fake_spec


def test_seed_is_a_function_of_coordinates(tmp_path):
    small = {t.task_id: t.seed for t in make_tasks(fake_spec(tmp_path, realizations=3))}
    large = {t.task_id: t.seed for t in make_tasks(fake_spec(tmp_path, realizations=7))}
    assert all(large[k] == v for k, v in small.items())
    # Adding a size at the end keeps the earlier cells' seeds (indices unchanged).
    more = {t.task_id: t.seed for t in make_tasks(
        fake_spec(tmp_path, sizes=("50um", "100um", "200um"), realizations=3))}
    assert all(more[k] == v for k, v in small.items())
    other_root = {t.task_id: t.seed for t in make_tasks(fake_spec(tmp_path, root_seed=8))}
    assert not set(other_root.values()) & set(small.values())


def test_seed_matches_seedsequence_and_has_no_collisions():
    ss = np.random.SeedSequence(5, spawn_key=(1, 2, 3))
    assert task_seed_sequence(5, 1, 2, 3).entropy == ss.entropy
    assert task_seed(5, 1, 2, 3) == int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
    seeds = [task_seed(2018, i, j, k) for i in range(5) for j in range(10) for k in range(70)]
    assert len(set(seeds)) == len(seeds) and all(0 <= s < 2**63 for s in seeds)


def test_streams_of_neighbouring_tasks_are_uncorrelated():
    # 400 tasks' first 500 normals: |r| of independent N(0,1) pairs has sd 1/sqrt(500) ≈ 0.045;
    # the largest of 399 neighbour correlations stays below 5 sd with probability > 0.999.
    draws = np.array([np.random.default_rng(task_seed(1, 0, 0, k)).standard_normal(500)
                      for k in range(400)])
    r = np.array([np.corrcoef(draws[k], draws[k + 1])[0, 1] for k in range(399)])
    assert np.max(np.abs(r)) < 5 / np.sqrt(500)


@pytest.mark.parametrize("bad", [(-1, 0, 0, 0), (0, -1, 0, 0), (0, 0, 0, 1.5), (True, 0, 0, 0)])
def test_bad_coordinates(bad):
    with pytest.raises(InputError):
        task_seed(*bad)
