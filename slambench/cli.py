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
data_app = typer.Typer(
    help="The standard datasets built in: list them (`slambench data list`), download them (`slambench data fetch`).",
    no_args_is_help=True,
    rich_markup_mode=None,
)
app.add_typer(data_app, name="data")

Command = TypeVar("Command", bound=Callable[..., Any])


def fail(message: str, code: int = 2) -> typer.Exit:
    typer.echo(f"slambench: error: {message}", err=True)
    return typer.Exit(code)


def user_errors(command: Command) -> Command:
    """Turn a SlambenchError or an OSError raised by the command into one line on stderr and exit code 2."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except SlambenchError as error:
            raise fail(" ".join(str(error).split()), error.exit_code) from None
        except OSError as error:  # permission denied, disk full, a read-only folder, a file gone while read
            raise fail(os_error_line(error)) from None

    return wrapper  # type: ignore[return-value]


def os_error_line(error: OSError) -> str:
    """`PATH: what went wrong (ERRNO)`, the one line of an operating system error."""
    import errno as errno_names

    what = error.strerror or str(error) or type(error).__name__
    code = errno_names.errorcode.get(error.errno, "") if error.errno is not None else ""
    where = ": ".join(str(name) for name in (error.filename, error.filename2) if name is not None)
    return " ".join(f"{where + ': ' if where else ''}{what}{f' ({code})' if code else ''}".split())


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
    from slambench.engine.grid_file import load_grid
    from slambench.engine.progress import terminal_progress
    from slambench.engine.runner import run_grid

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


# -------------------------------------------------------------------------------------------------- tune


@app.command()
@user_errors
def tune(
    config: Annotated[Path, typer.Argument(help="A tuning file: a grid with a tuning: section.", show_default=False)],
    algorithm: Annotated[
        list[str] | None, typer.Option("--algorithm", help="A label to tune (repeatable) [default: every one].")
    ] = None,
    trials: Annotated[
        int | None, typer.Option("--trials", min=1, help="Trials per method [default: the file's].")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Tuning folder [default: results/<name>].")] = None,
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="Local worker processes; 1 runs in this process.")
    ] = 2,
    quiet: Annotated[bool, typer.Option("--quiet", help="Only the outcome of each method.")] = False,
) -> None:
    """Tune methods with Optuna on the file's training instances and judge them on its test instances.

    Per method: OUT/LABEL/tuned.yaml (the entry to paste in a grid), trials.csv, importances.csv, sweep.csv, the
    held-out results folder; OUT/held_out.md gathers the held-out tables. A killed tuning resumes where it was.
    """
    from slambench.tuning import load_tuning
    from slambench.tuning import tune as tune_plan

    plan = load_tuning(config)
    labels = list(algorithm) if algorithm else list(plan.entries)
    for label in labels:
        plan.entry(label)
    folder = out if out is not None else RESULTS_ROOT / plan.name
    log = (lambda line: None) if quiet else (lambda line: typer.echo(line, err=True))
    try:
        outcomes = tune_plan(plan, labels, folder, trials=trials, workers=workers, log=log)
    except KeyboardInterrupt:
        typer.echo("slambench: interrupted; the trials and runs so far are stored, rerun to resume", err=True)
        raise typer.Exit(130) from None
    for outcome in outcomes:
        kept = "tuned" if outcome.improved else "defaults kept"
        best = outcome.best.describe() if outcome.best is not None else "no trial completed"
        typer.echo(
            f"{outcome.label}: {kept}; defaults {outcome.default.describe()}, best trial {best}"
            f" ({outcome.trials} completed, {outcome.pruned} pruned): {outcome.folder / 'tuned.yaml'}"
        )
    typer.echo(str(folder / "held_out.md"))


# -------------------------------------------------------------------------------------------------- status


@app.command()
@user_errors
def status(
    folder: Annotated[Path, typer.Argument(help="A results folder.", show_default=False)],
    as_json: Annotated[bool, typer.Option("--json", help="Print the status as one JSON object.")] = False,
) -> None:
    """Count the done, failed, missing and stale runs of a results folder against its stored grid.

    Also lists which slambench and algorithm versions made the stored runs. Exit code 0 when every run of
    the grid is done, 1 when some are missing or failed, 2 when the folder is not a results folder.
    """
    import json

    from slambench.engine.status import folder_status

    state = folder_status(folder)
    if as_json:
        typer.echo(json.dumps(state.to_json(), indent=2))
    else:
        for line in state.lines():
            typer.echo(line)
    raise typer.Exit(state.exit_code)


# -------------------------------------------------------------------------------------------------- merge


@app.command()
@user_errors
def merge(
    folders: Annotated[list[Path], typer.Argument(help="Results folders: parts of one grid.", show_default=False)],
    out: Annotated[Path, typer.Option("--out", help="The merged results folder (new).", show_default=False)],
) -> None:
    """Merge the runs of several results folders (parts of one grid run in different places) into one.

    Refuses, in one line with exit code 2, runs of the same id whose rows differ (but in timing), and grids that
    differ in anything but their seeds, maps, problems and algorithms (the merged grid holds the union of each).
    """
    from slambench.store.merge import merge_folders

    stored = merge_folders(folders, out)
    typer.echo(f"{out}: {stored} runs merged from {len(folders)} folders")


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
    html = "html"


class PlotKind(StrEnum):
    curves = "curves"
    boxplot = "boxplot"
    ecdf = "ecdf"
    poses = "poses"
    ceiling = "ceiling"
    comparisons = "comparisons"
    sensitivity = "sensitivity"
    tracks = "tracks"


class ExportFormat(StrEnum):
    ioh = "ioh"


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
    x: Annotated[
        XAxis,
        typer.Option("--x", help="Horizontal axis (ecdf: seconds for CPU seconds of the search, else evaluations)."),
    ] = XAxis.generation,
    metric: Annotated[Metric, typer.Option("--metric", help="What the curves show.")] = Metric.best,
    fmt: Annotated[FigureFormat, typer.Option("--format", help="Figure file format.")] = FigureFormat.png,
    log: Annotated[bool, typer.Option("--log", help="Logarithmic error axis.")] = False,
    kind: Annotated[
        PlotKind | None,
        typer.Option(
            "--kind",
            help="curves (mean curves), boxplot (final results), ecdf (runtime ECDFs over instances, seeds and "
            "targets), poses (final poses on the map), ceiling (each kernel's ceiling and each method's success "
            "against it), comparisons (p-value matrix of the pairwise tests and critical-difference diagram), "
            "sensitivity (a tuning folder: parameter importances and success against the two most important); "
            "a sequential folder (problems tracking, kidnapped) has ecdf (the fraction of windows localised against "
            "distance travelled and CPU seconds) and tracks (per map and problem its worst-solved window, a panel per "
            "method, each run replayed once for its candidates at the last scan) "
            "[default: curves and box plots; a sequential folder: ecdf and tracks].",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Figures per (map, problem): by default each algorithm's mean curve over seeds with a 95% band, and box
    plots of the final results; --kind picks one kind. A sequential folder: the localisation ECDFs and the tracks."""
    from slambench.report.plots import plot_folder

    for each in results_folders(folder):
        replays = _replays(each) if kind in (None, PlotKind.tracks) else None
        paths = plot_folder(
            each,
            x=x.value,
            metric=metric.value,
            fmt=fmt.value,
            log=log,
            kind=None if kind is None else kind.value,
            replays=replays,
        )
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
    side_by_side: Annotated[
        list[str] | None,
        typer.Option(
            "--side-by-side",
            metavar="OURS,THEIRS",
            help=(
                "Also two labels side by side per cell (success, their difference judged by instance with Holm over"
                " the file, error, CPU; side_by_side.md)."
            ),
        ),
    ] = None,
    per_reference_second: Annotated[
        bool,
        typer.Option(
            "--per-reference-second",
            help="CPU seconds divided by each run's machine calibration, so that runs of two machines compare.",
        ),
    ] = False,
) -> None:
    """Ranking per (map, problem): success rate, then ERT to the success target; pairwise tests; ERT per target;
    fixed budgets; the final E table. Printed and written to the folder (summary.md, summary.csv; --format html
    also writes report.html, one self-contained page with the figures, and prints its path). A sequential folder
    (problems tracking, kidnapped): success, time and CPU to localise, ATE, RPE per (map, problem) and pooled per
    problem, ranked by success then CPU to localise; its HTML page shows the track figures, replaying one run per
    panel unless `slambench plot DIR --kind tracks` drew them after the last run was stored."""
    from slambench.analysis.claims import claims_folder
    from slambench.analysis.sequences import is_sequential_folder
    from slambench.report.side_by_side import parse_pair
    from slambench.report.summary import report_folder

    pairs = [parse_pair(text) for text in side_by_side or ()]
    folders = results_folders(folder)
    for each in folders:
        replays = _replays(each) if fmt is ReportFormat.html else None
        text = report_folder(each, fmt.value, pairs, per_reference_second=per_reference_second, replays=replays)
        if len(folders) > 1 or folder is None:
            typer.echo(f"== {each}")
        typer.echo(str(each / "report.html") if fmt is ReportFormat.html else text)
        if claims and is_sequential_folder(each):
            typer.echo("--claims: the paper's claims are about single-scan runs; this folder is sequential")
        elif claims:
            typer.echo(claims_folder(each))


def _replays(folder: Path) -> Callable[[str], Any]:
    """run id -> the replay of that stored sequential run (engine.replay), which the report layer may not import;
    each replay is announced on stderr. Nothing is replayed until a track figure asks."""
    from slambench.engine.replay import replay_candidates

    return replay_candidates(folder, log=lambda line: typer.echo(f"slambench: {line}", err=True))


# -------------------------------------------------------------------------------------------------- export


@app.command()
@user_errors
def export(
    folder: Annotated[Path, typer.Argument(help="A results folder.", show_default=False)],
    fmt: Annotated[ExportFormat, typer.Option("--format", help="Export format.")] = ExportFormat.ioh,
    out: Annotated[Path | None, typer.Option("--out", help="Output folder [default: DIR/ioh].")] = None,
) -> None:
    """Export the runs for other tools: --format ioh writes IOHprofiler files (JSON meta and .dat data, one
    function per (map, problem), one folder per algorithm) that IOHanalyzer and iohinspector read."""
    from slambench.report.ioh import export_ioh

    target = out if out is not None else folder / "ioh"
    paths = export_ioh(folder, target)
    typer.echo(f"{folder}: {len(paths)} IOHprofiler files in {target}")


# -------------------------------------------------------------------------------------------------- maps


@maps_app.callback(invoke_without_command=True)
@user_errors
def maps(
    context: typer.Context,
    truth: Annotated[
        bool,
        typer.Option(
            "--truth",
            help="Check every usable query scan of each log against its data (answers.truth: a bnb solve each, "
            "cached) and list the rule's refusals.",
        ),
    ] = False,
) -> None:
    """List the built-in maps and the suites they give."""
    if context.invoked_subcommand is not None:
        return
    from slambench.report.map_listing import map_listing

    for line in map_listing(truth=truth):
        typer.echo(line)


@maps_app.command("show")
@user_errors
def maps_show(
    name: Annotated[
        str,
        typer.Argument(
            help="A built-in map name, or a map entry as in a grid file, e.g. '{name: real, queries: 12}'.",
            show_default=False,
        ),
    ],
    queries: Annotated[int | None, typer.Option("--queries", help="Draw the suite of N instances.")] = None,
    query_seed: Annotated[int | None, typer.Option("--query-seed", help="The suite's seed [default: 0].")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Image file [default: results/maps/NAME.png].")] = None,
) -> None:
    """Draw a map, its scan at the ground-truth pose and the pose itself to an image; a suite as a contact sheet."""
    from slambench.maps import parse_entry
    from slambench.report.maps import draw_map, draw_suite

    entry = _map_entry(name)
    if queries is not None:
        entry["queries"] = queries
    if query_seed is not None:
        entry["query_seed"] = query_seed
    parsed = parse_entry(entry)
    if parsed.is_suite:
        stem = f"{parsed.name}-suite-{parsed.suite_count}-{parsed.query_seed or 0}"
        path = draw_suite(parsed.entry, out if out is not None else MAPS_FOLDER / f"{stem}.png")
    else:
        path = draw_map(parsed.entry, out if out is not None else MAPS_FOLDER / f"{parsed.name}.png")
    typer.echo(str(path))


# -------------------------------------------------------------------------------------------------- data


@data_app.command("list")
@user_errors
def data_list() -> None:
    """The registered datasets: name, building, size, FLASER scans, and where the file is (or that it is not local).

    SLAMBENCH_DATA=DIR names a folder holding the files as distributed; it is looked in first, then the download
    cache."""
    from slambench.maps.datasets import DATASETS, local_path

    for name, entry in DATASETS.items():
        found = local_path(name)
        where = f"local: {found}" if found is not None else "not local"
        typer.echo(f"{name:18s} {entry.building:46s} {entry.size / 1e6:5.2f} MB {entry.flaser:5d} scans  {where}")


@data_app.command("fetch")
@user_errors
def data_fetch(
    name: Annotated[str, typer.Argument(help="A dataset name (`slambench data list`), or all.", show_default=False)],
) -> None:
    """Download a dataset (or all) into the platform cache folder, checked against its registered sha256; a
    dataset already local (SLAMBENCH_DATA or the cache) is not downloaded again."""
    from slambench.maps import datasets

    names = list(datasets.DATASETS) if name == "all" else [datasets.dataset(name).name]
    for each in names:
        typer.echo(f"{each}: {datasets.path(each)}")


def _map_entry(text: str) -> dict:
    """A built-in name, or a YAML mapping (a grid file's map entry)."""
    import yaml

    from slambench.maps import parse_entry

    if not text.lstrip().startswith("{"):
        return {"name": text}
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        raise SlambenchError(f"not a YAML mapping: {text!r}", key="NAME") from None
    return parse_entry(value).entry


def entry_point() -> None:  # `python -m slambench.cli`
    app(prog_name="slambench")


if __name__ == "__main__":
    sys.exit(entry_point())
