"""The `gpr` command line: argument parsing and printing only; each command calls one library function."""

from __future__ import annotations

import logging
import sys

import typer
from rich.console import Console
from rich.logging import RichHandler

from gprcli import __version__
from gprcli.errors import GprError, InputError

app = typer.Typer(
    name="gpr",
    help="Relative pose and floor plan from two or more 360-degree panoramas of one room (GPR-Net).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(stderr=True)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"gpr {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Show the version."),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Log debug messages."),
) -> None:
    """gprcli: `gpr reconstruct a.jpg b.jpg -o room.obj`."""
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(message)s",
        handlers=[RichHandler(console=console, show_path=False, show_time=False)],
        force=True,
    )


def fail(error: GprError) -> None:
    """Print one clear line for a domain error and exit: 2 for bad input, 1 otherwise."""
    console.print(f"[bold red]error:[/] {error}", highlight=False)
    raise typer.Exit(2 if isinstance(error, InputError) else 1)


def run() -> None:  # pragma: no cover - console entry point alias
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
