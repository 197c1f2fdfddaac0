"""CLI: ``ratescale simulate`` — one specimen pulled at a constant strain rate.

::

    ratescale simulate --size 100um --rate 1e4 --seed 7 [--material FILE] [--out DIR]
                       [--json] [--check-dt] [--uniform-field] [--threads 1]
                       [--integrator auto|implicit|explicit|quasistatic]

Prints σ_N, strain at peak, modulus, bodies, facets, steps, wall time (or one JSON object with
``--json``). ``--out DIR`` writes ``curve.csv``, ``stress_strain.png``, ``damage_midplane.png``,
``facets.vtu`` (facet polygons with damage at peak and at the end) and ``result.npz``
(:func:`ratescale.report.result_file.load_result`).
"""

from __future__ import annotations

from typing import Optional

import typer


def simulate_cmd(
    size: str = typer.Option("100um", "--size", help="Specimen size D (= width L): 100um."),
    rate: str = typer.Option("1e4", "--rate", help="Strain rate, 1/s: 1, 1e4, 1e4/s."),
    seed: int = typer.Option(7, "--seed", help="Seed of the realization (>= 0)."),
    thickness: str = typer.Option("10um", "--thickness", help="Thickness b."),
    lmin: str = typer.Option("6um", "--lmin", help="Minimum nucleus distance l_min."),
    material: Optional[str] = typer.Option(None, "--material", help="Material TOML file."),
    out: Optional[str] = typer.Option(None, "--out", help="Output directory."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    check_dt: bool = typer.Option(False, "--check-dt",
                                  help="Rerun with half the time step; report the change of σ_N."),
    uniform_field: bool = typer.Option(False, "--uniform-field", help="h = 1 on every facet."),
    dt_scale: float = typer.Option(1.0, "--dt-scale", help="Multiplies the automatic time step."),
    threads: int = typer.Option(1, "--threads",
                                help="Threads of the sparse solver and the facet pass (1: one "
                                     "core, as campaigns run; a large run alone on the machine "
                                     "may take more)."),
    integrator: str = typer.Option(
        "auto", "--integrator",
        help="Time integration: auto (explicit central differences from ~640/s on; below, "
             "implicit Newmark whose cut steps may go explicit), implicit, explicit, or "
             "quasistatic (static equilibrium up to where the static path snaps or passes "
             "its peak, then as auto; only where auto is implicit)."),
) -> None:
    """Simulate one specimen in uniaxial tension (discrete model, explicit or implicit
    dynamics)."""
    import json
    import pathlib

    from ratescale.discrete.options import SolverOptions
    from ratescale.discrete.realization import build_realization
    from ratescale.discrete.simulate import simulate
    from ratescale.errors import ConvergenceError, InputError
    from ratescale.paths import check_output_dir
    from ratescale.units import parse_rate, parse_size

    if seed < 0:
        raise InputError(f"--seed {seed} must be a non-negative integer")
    if out is not None:
        check_output_dir(out)
    D = parse_size(size)
    strain_rate = parse_rate(rate)
    mat = None
    if material is not None:
        from ratescale.discrete.material import load_material

        mat = load_material(material)
    if threads < 1:
        raise InputError(f"--threads {threads} must be at least 1")
    options = SolverOptions(dt_scale=dt_scale, blas_threads=threads, integrator=integrator)
    meso, law, info = build_realization(size=(D, D, parse_size(thickness)), seed=seed,
                                        l_min=parse_size(lmin), material=mat,
                                        uniform_field=uniform_field)

    def run(opts, label):
        try:
            return _run(opts, label)
        except ConvergenceError as err:
            hint = ("" if opts.dt_scale <= 1 else
                    f"; it was asked with --dt-scale {opts.dt_scale:g}: try 1 or less")
            raise InputError(f"the simulation did not converge: {err}{hint}") from None

    def _run(opts, label):
        if as_json:
            return simulate(meso, law, strain_rate, opts)
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(TextColumn(label), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                      TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                      transient=True) as bar:
            task = bar.add_task(label, total=1.0, info="")
            return simulate(meso, law, strain_rate, opts,
                            progress=lambda f, i: bar.update(task, completed=f, info=i))

    result = run(options, "simulate")
    result.info.update(info)
    summary = result.summary()
    if check_dt:
        from ratescale.discrete.stepping import halved_time_step, time_step_change

        half = run(halved_time_step(options), "Δt/2")
        change = time_step_change(result, half)
        summary["check_dt_nominal_strength_half_pa"] = half.nominal_strength
        summary["check_dt_relative_change"] = change
    if out is not None:
        from ratescale.report.figures_meso import plot_midplane
        from ratescale.report.figures_sim import plot_stress_strain, write_curve_csv
        from ratescale.report.result_file import save_result
        from ratescale.report.vtk import write_facets_vtu

        outdir = pathlib.Path(out)
        outdir.mkdir(parents=True, exist_ok=True)
        title = f"D = {D * 1e6:g} µm, ε̇ = {strain_rate:g}/s, seed {seed}"
        write_curve_csv(result, outdir / "curve.csv")
        plot_stress_strain(result, outdir / "stress_strain.png", title)
        f = result.fields()
        plot_midplane(meso, f["damage_at_peak"], outdir / "damage_midplane.png",
                      title=f"damage at peak, {title}", cmap="magma_r", label="facet damage ω at peak (-)",
                      vmin=0.0, vmax=1.0)
        write_facets_vtu(outdir / "facets.vtu", meso,
                         {"damage_at_peak": f["damage_at_peak"], "damage_final": f["damage_final"],
                          "h": law.h})
        save_result(outdir / "result.npz", result)
        summary["out"] = str(outdir)
    if as_json:
        typer.echo(json.dumps(summary, default=float))
        return
    from ratescale.discrete.stopping import describe

    stopped = describe(summary["stop_reason"], options)
    lines = [
        f"nominal strength σ_N   {summary['nominal_strength_pa'] / 1e6:.2f} MPa",
        f"strain at peak         {summary['strain_at_peak']:.4e}",
        f"initial modulus        {summary['initial_modulus_pa'] / 1e9:.1f} GPa",
        f"reaction strength      {summary['reaction_strength_x1min_pa'] / 1e6:.2f} / "
        f"{summary['reaction_strength_x1max_pa'] / 1e6:.2f} MPa (x1 = 0 / D)",
        f"bodies / facets        {summary['n_bodies']} / {summary['n_facets']}",
        f"steps / iterations     {summary['steps']} / {summary['iterations']} "
        f"({summary['factorizations']} factorisations, {summary['explicit_steps']} explicit "
        f"steps, {summary['cuts']} cuts, {summary.get('stalls', 0)} of them stalled)",
        f"integrator             {summary['integrator']} (Δt0 {summary['dt0_s']:.3g} s"
        + (f", explicit limit 2/ω_max {summary['dt_crit_s']:.3g} s)"
           if summary["dt_crit_s"] == summary["dt_crit_s"] else ")"),  # NaN: not computed
        f"stopped                {stopped}",
        f"energy balance error   {summary['energy_error']:.2e}",
        f"wall time              {summary['wall_s']:.2f} s",
    ]
    if check_dt:
        lines.append(f"σ_N with Δt/2          {summary['check_dt_nominal_strength_half_pa'] / 1e6:.2f}"
                     f" MPa (change {100 * summary['check_dt_relative_change']:.2f} %)")
    if out is not None:
        lines.append(f"written to             {summary['out']}")
    typer.echo("\n".join(lines))


def register(app: typer.Typer) -> None:
    """Add this module's commands to the application."""
    app.command("simulate")(simulate_cmd)
