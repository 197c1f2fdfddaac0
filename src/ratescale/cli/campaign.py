"""CLI: ``ratescale campaign run | status | summary``.

Thin: each command parses, calls one library function of :mod:`ratescale.campaign`, prints.
"""

from __future__ import annotations

import pathlib
from typing import Optional

import typer

from ratescale.cli.usage import UsageGroup

campaign_app = typer.Typer(
    cls=UsageGroup,
    help="Run a grid of simulations (sizes × rates × realizations) into a resumable store; "
         "show its status and its statistics.",
    no_args_is_help=True,
)


def _console():
    """A rich console; wide enough for the tables when the output is a file or a pipe."""
    from rich.console import Console

    console = Console()
    return console if console.is_terminal else Console(width=160)


def _load_task_fn(text: str):
    """``MODULE:NAME`` → the callable (a user-supplied task function)."""
    import importlib

    from ratescale.errors import InputError

    module_name, _, name = text.partition(":")
    if not module_name or not name:
        raise InputError(f"--task-fn {text!r} must be MODULE:NAME")
    try:
        return getattr(importlib.import_module(module_name), name)
    except (ImportError, AttributeError) as err:
        raise InputError(f"--task-fn {text!r} cannot be loaded: {err}") from None


#: ``campaign run`` exit statuses (also in its --help).
EXIT_TASKS_FAILED = 1
EXIT_USER_ERROR = 2


@campaign_app.command("run", epilog=(
    "Exit status: 0 when every task of the campaign is recorded done; 1 when tasks failed "
    "(no convergence, a crash, a killed worker; also failures of earlier runs not retried); "
    "2 for a user error: a bad campaign file or store path, a store of another spec or in use "
    "(nothing run), or tasks that all failed because of the spec (e.g. l_min larger than the "
    "specimen, more memory than the machine has); 130 when interrupted. Failed tasks are "
    "recorded in the store either way; stderr gets their count and the first error in one line."))
def run(
    file: pathlib.Path = typer.Argument(..., help="Campaign TOML file (see docs/campaign.md)."),
    workers: Optional[int] = typer.Option(
        None, "--workers", "-w", help="Local worker processes (default: the cores this "
                                      "process may use; 0: run in this process)."),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="Dask scheduler address, e.g. tcp://host:8786 (instead of "
                                  "local processes)."),
    slurm: bool = typer.Option(
        False, "--slurm", help="Run the tasks in SLURM jobs as the file's [slurm] table says "
                               "(queue, account, walltime, cores, memory, jobs, prologue; "
                               "docs/campaign.md), scaled adaptively; the store is written "
                               "here."),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run failed tasks again."),
    new_store: bool = typer.Option(
        False, "--new-store", help="If the store holds another spec's records, move it aside "
                                   "(STORE.superseded-TIME) and start a new one."),
    store: Optional[pathlib.Path] = typer.Option(
        None, "--store", help="Store directory (default: the file's `store`, else FILE.store)."),
    progress: bool = typer.Option(
        True, "--progress/--no-progress",
        help="Show progress: a bar on a terminal; into a log, lines on stderr (done, failed, "
             "elapsed, ETA) after each tenth of the run, a failure, or a minute."),
    task_fn: Optional[str] = typer.Option(
        None, "--task-fn", help="Advanced: MODULE:NAME of another task function "
                                "(default: the discrete simulation)."),
) -> None:
    """Run (or resume) a campaign: every task not yet recorded in the store."""
    from ratescale.campaign.runner import run_campaign
    from ratescale.campaign.spec import load_spec
    from ratescale.paths import check_output_dir

    spec = load_spec(file)
    if store is not None:
        spec = spec.with_store(store)
    if spec.store is not None:   # before SLURM jobs are asked for or any task runs
        check_output_dir(spec.store, "--store" if store is not None else "store")
    fn = _load_task_fn(task_fn) if task_fn else None
    if slurm:
        typer.echo(spec.slurm.describe(), err=True)
    try:
        report = run_campaign(spec, workers=workers, scheduler=scheduler, slurm=slurm,
                              retry_failed=retry_failed, new_store=new_store, task_fn=fn,
                              progress=progress)
    except KeyboardInterrupt:
        typer.echo(f"interrupted: the finished records are kept in {spec.store}; run the same "
                   "command again to resume", err=True)
        raise typer.Exit(130) from None
    if report.superseded is not None:
        typer.echo(f"old store of another spec moved to {report.superseded}")
    typer.echo(
        f"store {report.store}: ran {report.ran} ({report.succeeded} ok, {report.failed} "
        f"failed), {report.already_done} already done, {report.corrupt} corrupt redone, "
        f"{report.skipped_failed} failed not retried; {report.wall_s:.1f} s on {report.backend}")
    if report.n_failed:
        parts = []
        if report.failed:
            parts.append(f"{report.failed} of the {report.ran} tasks run failed")
        if report.skipped_failed:
            parts.append(f"{report.skipped_failed} failed earlier, not retried")
        typer.echo(" ".join(
            f"ratescale: error: {'; '.join(parts)} (store {str(report.store)!r}); first error: "
            f"{report.first_error}; see `ratescale campaign status {report.store}`, rerun with "
            "--retry-failed to try them again".split()), err=True)
        raise typer.Exit(EXIT_USER_ERROR if report.input_errors_only else EXIT_TASKS_FAILED)


@campaign_app.command("status")
def status(
    store: pathlib.Path = typer.Argument(..., help="Campaign store directory."),
    errors: int = typer.Option(5, "--errors", help="How many failures to list."),
) -> None:
    """Done / failed / remaining tasks per (size, rate)."""
    from rich.table import Table

    from ratescale.campaign.store import open_store

    st = open_store(store)
    rows = st.status()
    spec = st.spec
    table = Table(title=f"campaign {spec.name!r}: {store}")
    counts = ["done", "failed", "remaining"]
    if any(r["damaged"] for r in rows):   # a column only when some record is damaged
        counts.append("damaged")
    for name in ("size [µm]", "rate [1/s]", *counts):
        table.add_column(name, justify="right")
    for r in rows:
        table.add_row(f"{r['size_m'] * 1e6:g}", f"{r['rate_per_s']:g}",
                      *(str(r[k]) for k in counts))
    totals = {k: sum(r[k] for r in rows) for k in ("done", "failed", "remaining", "damaged")}
    table.add_row("all", "", *(str(totals[k]) for k in counts), style="bold")
    console = _console()
    console.print(table)
    if totals["damaged"]:
        console.print(f"damaged records: {totals['damaged']} (a file truncated or altered: a "
                      "checksum does not match), counted as remaining; `ratescale campaign run` "
                      "moves them to quarantine/ and runs their tasks again",
                      markup=False, highlight=False, soft_wrap=True)
    from ratescale.campaign.summary import remaining_cost

    cost = remaining_cost(st.table(), rows)
    line = f"CPU time so far: {cost['spent_cpu_s'] / 3600:.2f} h"
    if totals["remaining"]:
        line += (f"; the remaining tasks need about {cost['remaining_cpu_s'] / 3600:.1f} CPU-hours "
                 "(each cell's median CPU time per finished task)")
        if cost["cells_unestimated"]:
            line += (f", plus {cost['tasks_unestimated']} tasks of {cost['cells_unestimated']} "
                     "cells with none finished yet")
    console.print(line, markup=False, highlight=False)
    failures = st.failures()
    for f in failures[:errors]:
        console.print(f"failed {f['task_id']} (size {f['size_m'] * 1e6:g} µm, rate "
                      f"{f['rate_per_s']:g}/s, seed {f['seed']}, attempts {f['attempts']}): "
                      f"{f['error']}  [log: {store / 'logs' / (f['task_id'] + '.log')}]",
                      markup=False, highlight=False)
    if len(failures) > errors:
        console.print(f"... and {len(failures) - errors} more failures")


@campaign_app.command("summary")
def summary(
    store: pathlib.Path = typer.Argument(..., help="Campaign store directory."),
    csv: Optional[pathlib.Path] = typer.Option(None, "--csv", help="Also write the table as "
                                                                  "CSV (SI units)."),
    value: str = typer.Option("nominal_strength_pa", "--value",
                              help="Column to summarise (a scalar of the records)."),
) -> None:
    """Count, mean, std, CoV and 95 % confidence intervals of σ_N per (size, rate)."""
    from rich.table import Table

    from ratescale.campaign.store import open_store, table_to_csv
    from ratescale.campaign.summary import summarize

    st = open_store(store)
    stats = summarize(st.table(), value=value)
    scale, unit = (1e-6, "MPa") if value.endswith("_pa") else (1.0, "")
    table = Table(title=f"{value} per (size, rate): {store}")
    for name in ("size [µm]", "rate [1/s]", "n", "failed", f"mean [{unit}]", f"std [{unit}]",
                 "CoV [%]", "95% CI of mean", "95% CI of std"):
        table.add_column(name, justify="right", no_wrap=True)
    for i in range(stats["size_m"].size):
        def f(key: str) -> str:
            return f"{stats[key][i] * scale:.4g}"

        table.add_row(f"{stats['size_m'][i] * 1e6:g}", f"{stats['rate_per_s'][i]:g}",
                      str(stats["count"][i]), str(stats["n_failed"][i]), f("mean"), f("std"),
                      f"{100 * stats['cov'][i]:.3g}", f"[{f('mean_ci_low')}, {f('mean_ci_high')}]",
                      f"[{f('std_ci_low')}, {f('std_ci_high')}]")
    _console().print(table)
    if csv is not None:
        csv.write_text(table_to_csv(stats))
        typer.echo(f"wrote {csv}")


def register(app: typer.Typer) -> None:
    """Add the ``campaign`` command group to the application."""
    app.add_typer(campaign_app, name="campaign")
