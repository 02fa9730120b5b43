"""What `slambench run` shows while a grid runs: on stderr always (stdout carries only results and summaries).

A progress display hears from run_grid: the plan (`start`), each stored result (`advance`), the end (`stop`).
"""

from __future__ import annotations

import sys
from typing import Any, Protocol

from slambench.engine.grid import RunSpec


class Progress(Protocol):
    """What run_grid tells its caller: the plan, then each stored result, then the end."""

    def start(self, total: int, skipped: int) -> None: ...

    def advance(self, spec: RunSpec, run: dict[str, Any]) -> None: ...

    def stop(self) -> None: ...


class SilentProgress:
    """Nothing at all (`--quiet`, and the library's default)."""

    def start(self, total: int, skipped: int) -> None:
        pass

    def advance(self, spec: RunSpec, run: dict[str, Any]) -> None:
        pass

    def stop(self) -> None:
        pass


class LineProgress:
    """One plain line per finished run, for logs and pipes (stderr unless given another stream)."""

    def __init__(self, stream: Any = None) -> None:
        self.stream = stream
        self.done = 0
        self.total = 0

    def start(self, total: int, skipped: int) -> None:
        self.total = total
        self._print(f"{total} runs to do, {skipped} already stored")

    def advance(self, spec: RunSpec, run: dict[str, Any]) -> None:
        self.done += 1
        status = "ok" if run["status"] == "ok" else f"FAILED ({run['message']})"
        seconds = run["elapsed_s"]
        self._print(f"[{self.done}/{self.total}] {spec.cell}: {status} in {seconds:.2f} s")

    def stop(self) -> None:
        pass

    def _print(self, text: str) -> None:
        print(text, file=self.stream or sys.stderr, flush=True)


class BarProgress:
    """A rich progress bar (runs done of total, failures, time left) for a terminal, on stderr."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
        from rich.progress import Progress as RichProgress

        self.failed = 0
        self.bar = RichProgress(
            TextColumn("[bold]runs"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[failures]}"),
            TimeElapsedColumn(),
            TextColumn("left"),
            TimeRemainingColumn(),
            console=Console(stderr=True),
        )
        self.task = self.bar.add_task("runs", total=0, failures="")

    def start(self, total: int, skipped: int) -> None:
        self.bar.update(self.task, total=total)
        if skipped:
            self.bar.console.print(f"{skipped} runs already stored, skipped")
        self.bar.start()

    def advance(self, spec: RunSpec, run: dict[str, Any]) -> None:
        if run["status"] != "ok":
            from rich.text import Text

            self.failed += 1
            self.bar.console.print(Text.assemble(("failed ", "red"), f"{spec.cell}: {run['message']}"))
        self.bar.update(self.task, advance=1, failures=f"[red]{self.failed} failed[/red]" if self.failed else "")

    def stop(self) -> None:
        self.bar.stop()


def terminal_progress(quiet: bool = False) -> Progress:
    """Nothing when quiet; else the bar when stderr is a terminal, plain lines otherwise."""
    if quiet:
        return SilentProgress()
    return BarProgress() if sys.stderr.isatty() else LineProgress()
