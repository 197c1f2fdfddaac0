"""Fig. 6 from a store: the mesostructure generated again from each record's seed carries the
stored damage onto the mid-plane; the page says what the store holds."""

import sys
import pathlib

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from report_store import BAND, build_store  # noqa: E402

import ratescale  # noqa: E402
from ratescale.report.html import store_description  # noqa: E402
from ratescale.report.midplane_maps import map_sizes, midplane_maps  # noqa: E402

SIZES = ("50um", "70um", "100um")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return build_store(tmp_path_factory.mktemp("mid") / "s", sizes=SIZES, rates=(1.0, 1e5),
                       realizations=3, keep_fields="first")


def _first_fields(store, seeds_from=None):
    """{(rate index, size index): (fields of realization 0, seed)} as write_report gathers."""
    t = store.table()
    spec = store.spec
    out = {}
    for i, r in enumerate(spec.rates):
        for j, d in enumerate(spec.sizes):
            row = np.flatnonzero((t["size_index"] == j) & (t["rate_index"] == i)
                                 & (t["realization"] == 0))[0]
            src = row if seeds_from is None else seeds_from(t, i, j)
            out[(i, j)] = (store.fields(d, r, 0), int(t["seed"][src]))
    return out


def test_maps_are_the_smallest_and_largest_size_at_every_rate(store):
    spec = store.spec
    maps, mismatched = midplane_maps(np.array(spec.sizes), np.array(spec.rates),
                                     _first_fields(store), spec.thickness, spec.l_min)
    assert mismatched == []
    assert [(m["size"], m["rate"]) for m in maps] == [(50e-6, 1.0), (50e-6, 1e5),
                                                     (100e-6, 1.0), (100e-6, 1e5)]
    for mp in maps:
        D = mp["size"]
        seg = mp["segments"]
        assert seg.shape == (mp["damage"].size, 2, 2) and seg.shape[0] > 0
        assert np.all(seg >= -1e-12 * D) and np.all(seg <= D * (1 + 1e-12))
        # the store's damage sits on facets whose centroid is within BAND*D/2 of x1 = D/2; a
        # facet reaches at most about one cell (< 3 l_min) from its centroid
        mid = seg[:, :, 0].mean(axis=1)
        hit = mp["damage"] > 0
        assert hit.any()
        assert np.all(np.abs(mid[hit] - D / 2) <= 0.5 * BAND[mp["rate"]] * D + 3 * spec.l_min)
        f = store.fields(D, mp["rate"], 0)
        assert mp["damaged_fraction"] == pytest.approx(np.mean(f["damage_at_peak"] > 0))


def test_map_of_another_seed_is_refused(store):
    spec = store.spec
    # every cell given the seed of the next size's realization 0: another mesostructure
    fields = _first_fields(store, lambda t, i, j: np.flatnonzero(
        (t["size_index"] == (j + 1) % 3) & (t["rate_index"] == i) & (t["realization"] == 0))[0])
    maps, mismatched = midplane_maps(np.array(spec.sizes), np.array(spec.rates), fields,
                                     spec.thickness, spec.l_min)
    assert maps == [] and len(mismatched) == 4


def test_map_sizes():
    sizes = np.array([200e-6, 50e-6, 100e-6])
    assert map_sizes(sizes, [(0, 0), (1, 2), (0, 1)]) == [1, 0]
    assert map_sizes(sizes, [(0, 2), (3, 2)]) == [2]
    assert map_sizes(sizes, []) == []


def test_store_description_counts_cells_and_realizations(store):
    t = store.table()
    keep = ~((t["size_index"] == 2) & (t["rate_index"] == 1) & (t["realization"] == 2))
    part = {k: v[keep] for k, v in t.items()}
    part["status"] = np.where((part["size_index"] == 0) & (part["realization"] == 1),
                              "failed", part["status"])
    text = " ".join(store_description(store.spec, store.manifest, part))
    # 3 x 2 cells x 3 planned; one missing, two failed (size 0 at both rates): 15 done
    assert "3 sizes D = 50, 70, 100 µm × 2 strain rates 1, 100000 /s = 6 cells" in text
    assert "3 realizations per cell planned (18 simulations)" in text
    assert "15 realizations done (2–3 per cell, 3 of 6 cells complete), 2 failed" in text
    assert f"Written by ratescale {ratescale.__version__}" in text
    assert "facet fields kept for realization 0 of each cell" in text


def test_page_opens_with_what_the_store_holds(store, tmp_path):
    from ratescale.report.html import write_report

    page = write_report(store, None, tmp_path).read_text()
    head = page.split("<h2>Contents</h2>")[0]
    assert "<ul></ul>" not in page
    assert "= 6 cells" in head and "18 realizations done" in head
    assert "created 20" in head and " UTC" in head
    assert 'src="fig6_damage_maps.png"' in page
    assert "One realization of D = 50 µm and 100 µm per rate" in page
