"""CLI: ``ratescale mesh`` — one random specimen with its strength field, for ParaView.

::

    ratescale mesh --size 200um [--width 200um --thickness 10um --lmin 6um] --seed 1 --out DIR

Writes ``DIR/cells.vtu`` (polyhedral cells), ``DIR/facets.vtu`` (facet polygons with the field
h), ``DIR/midplane.png`` (h on the facets cut by the mid-plane) and prints a one-line summary.
The geometry and the field draw from two generators spawned from ``SeedSequence(seed)``
(first geometry, then field), so the same seed gives the same specimen and field.
"""

from __future__ import annotations

from typing import Optional

import typer


def mesh(
    size: str = typer.Option("200um", "--size", help="Specimen size D along x1 (loading): "
                             "200um, 0.2mm."),
    width: Optional[str] = typer.Option(None, "--width", help="Width L along x2 "
                                        "(default: = size)."),
    thickness: str = typer.Option("10um", "--thickness", help="Thickness b along x3."),
    lmin: str = typer.Option("6um", "--lmin", help="Minimum nucleus distance l_min."),
    seed: int = typer.Option(1, "--seed", help="Root seed of this realization (>= 0)."),
    out: str = typer.Option(..., "--out", help="Output directory (created if needed)."),
    density: float = typer.Option(3260.0, "--density", help="Mass density, kg/m^3."),
    max_rejections: int = typer.Option(10_000, "--max-rejections",
                                       help="Consecutive rejections ending each RSA stage."),
) -> None:
    """Generate a Voronoi specimen and its Gauss–Weibull field; write VTU files and a PNG."""
    import pathlib

    import numpy as np

    from ratescale.errors import InputError
    from ratescale.paths import check_output_dir
    from ratescale.meso import fields
    from ratescale.meso.geometry import generate
    from ratescale.report.figures_meso import plot_midplane
    from ratescale.report.vtk import write_cells_vtu, write_facets_vtu
    from ratescale.units import parse_size

    if seed < 0:
        raise InputError(f"--seed {seed} must be a non-negative integer")
    check_output_dir(out)
    D = parse_size(size)
    L = parse_size(width) if width is not None else D
    b = parse_size(thickness)
    l_min = parse_size(lmin)
    geo_seq, field_seq = np.random.SeedSequence(seed).spawn(2)
    meso = generate((D, L, b), l_min, np.random.default_rng(geo_seq), density=density,
                    max_rejections=max_rejections)
    spec = fields.FieldSpec()
    h = fields.sample(meso.facet_centroid, meso.size, spec, np.random.default_rng(field_seq)).h
    outdir = pathlib.Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    write_cells_vtu(outdir / "cells.vtu", meso)
    write_facets_vtu(outdir / "facets.vtu", meso, {"h": h})
    um = 1e6
    plot_midplane(meso, h, outdir / "midplane.png", cmap="viridis", label="field h (-)",
                  title=(f"Strength field h on the mid-plane facets, D = {D * um:g} µm, "
                         f"seed {seed}"))
    typer.echo(
        f"bodies {meso.n_bodies}, facets {meso.n_facets}, "
        f"mean facet area {meso.facet_area.mean() * um**2:.2f} µm², "
        f"mean l_ij {meso.facet_length.mean() * um:.2f} µm, "
        f"nucleus density {meso.generation['nucleus_density'] * 1e-18:.5f} µm⁻³, "
        f"h mean {h.mean():.4f} std {h.std():.4f} min {h.min():.4f} -> {outdir}")


def register(app: typer.Typer) -> None:
    """Add ``mesh`` to the application."""
    app.command("mesh")(mesh)
