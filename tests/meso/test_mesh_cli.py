"""``ratescale mesh``: files written, one-line summary, user errors as one line with exit 2."""

from __future__ import annotations

import re

import meshio
import numpy as np

from ratescale.cli.main import main


def test_mesh_writes_vtu_png_and_summary(tmp_path, capsys):
    out = tmp_path / "m"
    rc = main(["mesh", "--size", "50um", "--thickness", "10um", "--lmin", "6um", "--seed", "3",
               "--out", str(out)])
    assert rc == 0
    line = capsys.readouterr().out.strip()
    assert len(line.splitlines()) == 1
    fields = dict(re.findall(r"(bodies|facets) (\d+)", line))
    n_bodies, n_facets = int(fields["bodies"]), int(fields["facets"])
    assert "mean l_ij" in line and "h mean" in line
    facets = meshio.read(out / "facets.vtu")
    h = np.concatenate(facets.cell_data["h"])
    assert h.size == n_facets and np.all(h > 0)
    mean = float(re.search(r"h mean ([0-9.]+)", line).group(1))
    assert abs(mean - h.mean()) < 1e-4
    assert (out / "cells.vtu").stat().st_size > 0
    assert (out / "midplane.png").read_bytes()[:4] == b"\x89PNG"
    # same seed, same specimen and field
    rc = main(["mesh", "--size", "50um", "--seed", "3", "--out", str(tmp_path / "again")])
    assert rc == 0
    assert capsys.readouterr().out.split(" -> ")[0] == line.split(" -> ")[0]
    assert n_bodies > 50


def test_mesh_bad_input_is_one_line_exit_2(tmp_path, capsys):
    rc = main(["mesh", "--size", "50um", "--thickness", "5um", "--out", str(tmp_path)])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "smallest specimen dimension" in err
    rc = main(["mesh", "--size", "-3um", "--out", str(tmp_path)])
    assert rc == 2
    assert "positive" in capsys.readouterr().err
