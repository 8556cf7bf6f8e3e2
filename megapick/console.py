"""Terminal output for the CLI (rich): tables, progress bars, one-line errors."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

# Redirected output (CI logs, files) gets a wide console instead of rich's 80-column default, so tables are not clipped.
console = Console(width=None if sys.stdout.isatty() else 200)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 200)


def print_error(message: str) -> None:
    """One clear line on stderr."""
    err_console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)


def print_table(title: str, columns: Sequence[str], rows: Iterable[Sequence[object]]) -> None:
    rows = [list(r) for r in rows]
    table = Table(title=title, title_justify="left")
    for i, c in enumerate(columns):
        numeric = i > 0 and all(_numeric(r[i]) for r in rows if i < len(r))
        table.add_column(c, justify="right" if numeric else "left")
    for r in rows:
        table.add_row(*[_fmt(v) for v in r])
    console.print(table)


def _numeric(v: object) -> bool:
    """A cell that reads as a number (or is blank): such columns are right-aligned."""
    if v is None or isinstance(v, int | float) or str(v).strip() in ("", "-", "n/a"):
        return True
    try:
        float(str(v).replace("%", "").replace(",", "").strip())
    except ValueError:
        return False
    return True


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def progress(auto_refresh: bool = True) -> Progress:
    """A progress bar for long loops: ``with progress() as p: t = p.add_task("...", total=n)``.

    ``auto_refresh=False``: no refresh thread; the bar is drawn only on ``p.refresh()`` (a timed loop
    draws it between the timed steps, so that drawing does not take the CPU from them)."""
    return Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=False,
        auto_refresh=auto_refresh,
    )
