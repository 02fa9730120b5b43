"""The `slambench` command: parses, calls the library, prints. Every SlambenchError is one line and exit 2.

Library modules are imported inside the commands, so `slambench --help` stays fast and a command whose
module is broken does not take the others down.
"""

from __future__ import annotations

import contextlib
import functools
import sys
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

try:  # typer >= 0.29 vendors click and does not re-export UsageError; older typer uses click itself
    from typer._click import exceptions as click_errors
except ImportError:  # pragma: no cover - depends on the installed typer
    from click import exceptions as click_errors
from typer.core import TyperGroup

from slambench.errors import SlambenchError

RESULTS_ROOT = Path("results")
MAPS_FOLDER = RESULTS_ROOT / "maps"


class OneLineUsageError(click_errors.UsageError):
    """A bad option or argument, shown as one line like every other bad input (click adds usage and a hint)."""

    def show(self, file: Any = None) -> None:
        typer.echo(f"slambench: error: {self.format_message()}", err=True)


@contextlib.contextmanager
def _one_line_usage_errors():
    try:
        yield
    except click_errors.UsageError as error:
        if isinstance(error, OneLineUsageError | getattr(click_errors, "NoArgsIsHelpError", OneLineUsageError)):
            raise
        raise OneLineUsageError(" ".join(error.format_message().split()), error.ctx) from None


class OneLineErrorsGroup(TyperGroup):
    """The root command: option parsing errors of every command below it become OneLineUsageErrors."""

    def make_context(self, *args: Any, **kwargs: Any) -> typer.Context:
        with _one_line_usage_errors():
            return super().make_context(*args, **kwargs)

    def invoke(self, ctx: typer.Context) -> Any:
        with _one_line_usage_errors():
            return super().invoke(ctx)


app = typer.Typer(
    cls=OneLineErrorsGroup,
    name="slambench",
    help="Benchmark pose-search algorithms (ICP, SGA, PSO, QIGA, GAQPR) on 2D laser scan-to-map localization.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
maps_app = typer.Typer(help="List the built-in maps, or draw one (`slambench maps show NAME`).", rich_markup_mode=None)
app.add_typer(maps_app, name="maps")

Command = TypeVar("Command", bound=Callable[..., Any])


def fail(message: str, code: int = 2) -> typer.Exit:
    typer.echo(f"slambench: error: {message}", err=True)
    return typer.Exit(code)


def user_errors(command: Command) -> Command:
    """Turn a SlambenchError raised by the command into one line on stderr and exit code 2."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except SlambenchError as error:
            raise fail(" ".join(str(error).split()), error.exit_code) from None

    return wrapper  # type: ignore[return-value]


def _version(value: bool) -> None:
    if value:
        from slambench import __version__

        typer.echo(f"slambench {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """Benchmark pose-search algorithms on 2D laser scan-to-map localization."""


# -------------------------------------------------------------------------------------------------- run


@app.command()
@user_errors
def run(
    config: Annotated[Path, typer.Argument(help="The grid file (YAML).", show_default=False)],
    out: Annotated[Path | None, typer.Option("--out", help="Results folder [default: results/<name>].")] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, help="Local worker processes; 1 runs in this process. [default: 2]"),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="Run on a Dask cluster: its scheduler's address (tcp://host:8786), or local:N for a local cluster"
            " of N processes (needs slambench[dask]).",
        ),
    ] = None,
    force: Annotated[
        bool,
        typer.Option("--force", help="Rerun stored runs too; replace the runs of another grid held in the folder."),
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress display: only the summary (and errors).")] = False,
) -> None:
    """Run a grid: every map x problem x algorithm x seed not yet stored in the results folder.

    Exit code 0 when every run is ok, 1 when some failed (the others are stored), 2 for a bad command
    or grid file (nothing written). Runs already stored are skipped, failed ones are retried. Progress
    goes to stderr, the summary to stdout. Algorithms from your own modules: SLAMBENCH_PLUGINS=my.module
    (comma-separated) imports them everywhere, Dask workers included.
    """
    from slambench.config import load_grid
    from slambench.progress import terminal_progress
    from slambench.runner import run_grid

    if workers is not None and scheduler is not None:
        raise SlambenchError("give --workers (local processes) or --scheduler (a Dask cluster), not both")
    grid = load_grid(config)
    folder = out if out is not None else RESULTS_ROOT / grid.name
    try:
        outcome = run_grid(
            grid,
            folder,
            workers=workers or 2,
            scheduler=scheduler,
            force=force,
            progress=terminal_progress(quiet),
        )
    except KeyboardInterrupt:
        typer.echo("slambench: interrupted; the runs finished so far are stored, rerun to resume", err=True)
        raise typer.Exit(130) from None
    for note in outcome.notes:
        typer.echo(note)
    typer.echo(outcome.summary())
    raise typer.Exit(outcome.exit_code)


# -------------------------------------------------------------------------------------------------- status


@app.command()
@user_errors
def status(folder: Annotated[Path, typer.Argument(help="A results folder.", show_default=False)]) -> None:
    """Count the done, failed and missing runs of a results folder against its stored grid."""
    from slambench import store

    grid = store.read_grid(folder)
    if grid is None:
        raise SlambenchError("no grid.yaml: not a slambench results folder", source=folder)
    try:
        axes = [len(grid[key]) for key in ("maps", "problems", "algorithms", "seeds")]
    except (KeyError, TypeError):
        raise SlambenchError("grid.yaml lacks maps, problems, algorithms or seeds", source=folder) from None
    total = axes[0] * axes[1] * axes[2] * axes[3]
    statuses = list(store.stored_runs(folder).values())
    done, failed = statuses.count("ok"), statuses.count("failed")
    missing = total - done - failed
    typer.echo(f"{folder}: grid {grid.get('name')!r}, {total} runs: {done} done, {failed} failed, {missing} missing")
    if store.FolderLock(folder).is_held():
        typer.echo(f"a slambench run is writing it now ({store.FolderLock(folder).owner()})")


# -------------------------------------------------------------------------------------------------- plot, report


class XAxis(StrEnum):
    generation = "generation"
    evaluations = "evaluations"
    seconds = "seconds"


class Metric(StrEnum):
    best = "best"
    best_so_far = "best-so-far"
    translation_error = "translation-error"


class FigureFormat(StrEnum):
    png = "png"
    svg = "svg"
    pdf = "pdf"


class ReportFormat(StrEnum):
    md = "md"
    csv = "csv"


FolderArgument = Annotated[
    Path | None,
    typer.Argument(help="A results folder [default: every folder under results/ that holds runs].", show_default=False),
]


def results_folders(folder: Path | None) -> list[Path]:
    """`folder`, or every folder under ./results/ holding a runs/ folder (an error when there is none)."""
    if folder is not None:
        return [folder]
    found = sorted(path.parent for path in RESULTS_ROOT.glob("*/runs") if path.is_dir())
    if not found:
        raise SlambenchError(f"no results under {RESULTS_ROOT}/ (run `slambench run CONFIG` first, or give a folder)")
    return found


@app.command()
@user_errors
def plot(
    folder: FolderArgument = None,
    x: Annotated[XAxis, typer.Option("--x", help="Horizontal axis.")] = XAxis.generation,
    metric: Annotated[Metric, typer.Option("--metric", help="What the curves show.")] = Metric.best,
    fmt: Annotated[FigureFormat, typer.Option("--format", help="Figure file format.")] = FigureFormat.png,
    log: Annotated[bool, typer.Option("--log", help="Logarithmic error axis.")] = False,
) -> None:
    """One figure per (map, problem): each algorithm's mean curve over seeds with a 95% band."""
    from slambench.plots import plot_folder

    for each in results_folders(folder):
        paths = plot_folder(each, x=x.value, metric=metric.value, fmt=fmt.value, log=log)
        typer.echo(f"{each}: {len(paths)} figures")
        for path in paths:
            typer.echo(f"  {path}")


@app.command()
@user_errors
def report(
    folder: FolderArgument = None,
    fmt: Annotated[ReportFormat, typer.Option("--format", help="Printed table format.")] = ReportFormat.md,
    claims: Annotated[
        bool, typer.Option("--claims", help="Also check the paper's claims one by one (written to claims.md).")
    ] = False,
) -> None:
    """Summary table per (map, problem, algorithm), printed and written to the folder (summary.md, .csv)."""
    from slambench.analysis import report_folder
    from slambench.claims import claims_folder

    folders = results_folders(folder)
    for each in folders:
        text = report_folder(each, fmt.value)
        if len(folders) > 1 or folder is None:
            typer.echo(f"== {each}")
        typer.echo(text)
        if claims:
            typer.echo(claims_folder(each))


# -------------------------------------------------------------------------------------------------- maps


@maps_app.callback(invoke_without_command=True)
@user_errors
def maps(context: typer.Context) -> None:
    """List the built-in maps."""
    if context.invoked_subcommand is not None:
        return
    from slambench.maps import builtin_maps

    for name, description in builtin_maps().items():
        typer.echo(f"{name:12s} {description}")


@maps_app.command("show")
@user_errors
def maps_show(
    name: Annotated[str, typer.Argument(help="A built-in map name.", show_default=False)],
    out: Annotated[Path | None, typer.Option("--out", help="Image file [default: results/maps/NAME.png].")] = None,
) -> None:
    """Draw a map, its scan at the ground-truth pose and the pose itself to an image."""
    from slambench.maps.show import draw_map

    path = draw_map(name, out if out is not None else MAPS_FOLDER / f"{name}.png")
    typer.echo(str(path))


def entry_point() -> None:  # `python -m slambench.cli`
    app(prog_name="slambench")


if __name__ == "__main__":
    sys.exit(entry_point())
