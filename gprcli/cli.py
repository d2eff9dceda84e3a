"""The `gpr` command line: argument parsing and printing only; each command calls one library function."""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import os
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.logging import RichHandler
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from gprcli import __version__
from gprcli.atomic import write_text
from gprcli.errors import GprError, InputError
from gprcli.layout import LayoutConfig
from gprcli.metrics import AGGREGATE_KEYS

DEFAULT_LAYOUT = "raw"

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
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Show the version."
    ),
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


@contextlib.contextmanager
def progress_bar(description: str, total: int | None):
    """One Rich progress bar; yields a callable(advance) for library code."""
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
        disable=not console.is_terminal and bool(os.environ.get("GPR_NO_PROGRESS")),
    ) as bar:
        task = bar.add_task(description, total=total)
        yield lambda n=1: bar.advance(task, n)


def _layout_config(layout: str) -> LayoutConfig:
    if layout not in ("raw", "manhattan"):
        raise InputError(f"--layout must be raw or manhattan, got {layout!r}")
    return LayoutConfig(manhattan=layout == "manhattan")


@app.command("eval")
def eval_command(
    zind: Path = typer.Option(..., "--zind", help="ZInD root: one tour folder or a folder of tours."),
    method: str = typer.Option(
        "gprnet", help="gprnet, sift or oracle (ground-truth targets through the same chain)."
    ),
    split: str | None = typer.Option(None, help="train, val or test (needs zind_partition.json)."),
    limit: int | None = typer.Option(None, min=1, help="Evaluate at most this many pairs."),
    weights: Path | None = typer.Option(None, help="Checkpoint (default: the shipped weights)."),
    columns: int = typer.Option(256, min=8, help="Columns of the oracle's targets."),
    layout: str = typer.Option(DEFAULT_LAYOUT, help="Per-view polygon: raw or manhattan."),
    require_images: bool = typer.Option(
        True,
        help="Skip panoramas without an image (the protocol). --no-require-images lets oracle use every pair.",
    ),
    report: Path | None = typer.Option(None, help="Write the aggregate figures as JSON here."),
    csv_path: Path | None = typer.Option(None, "--csv", help="Write per-pair results as CSV here."),
) -> None:
    """Score a registration method on ZInD pairs (R/T-mAA, errors, 2D/3D IoU, delta_1)."""
    from gprcli.data.zind import find_pairs, load_root
    from gprcli.evaluate import evaluate, json_safe, write_csv
    from gprcli.metrics import aggregate

    try:
        if method != "oracle" and not require_images:
            raise InputError("--no-require-images only makes sense with --method oracle")
        panos = load_root(zind, split=split, require_images=require_images)
        pairs = find_pairs(panos)
        found = len(pairs)
        if limit is not None:
            pairs = pairs[:limit]
        if not pairs:
            raise InputError(f"{zind}: no pairs to evaluate ({len(panos)} usable panoramas)")
        console.print(f"{found} pairs found in {len(panos)} panoramas; evaluating {len(pairs)} with {method}")
        with progress_bar(f"eval {method}", len(pairs)) as advance:
            results = evaluate(pairs, method, weights, columns, _layout_config(layout), progress=advance)
        summary = aggregate(results)
        summary.update(method=method, root=str(zind), split=split, pairs_found=found, layout=layout)
        skipped = found - len(pairs)
        _print_summary(summary, results, skipped)
        if report is not None:
            write_text(report, json.dumps(json_safe(summary), indent=2) + "\n")
            console.print(f"report written to {report}")
        if csv_path is not None:
            write_csv(results, csv_path)
            console.print(f"per-pair results written to {csv_path}")
    except GprError as err:
        fail(err)


def _print_summary(summary: dict, results, skipped: int) -> None:
    table = Table(title=f"gpr eval: {summary['method']}", show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key in AGGREGATE_KEYS:
        value = summary[key]
        table.add_row(key, f"{value:.4f}" if isinstance(value, float) else str(value))
    if skipped:
        table.add_row("not evaluated (--limit)", str(skipped))
    Console().print(table)
    reasons = collections.Counter(r.reason for r in results if r.failed)
    for reason, count in reasons.most_common(5):
        console.print(f"  failed x{count}: {reason}", highlight=False)


@app.command("train")
def train_command(
    data: list[Path] = typer.Option(..., "--data", help="Training root (ZInD layout); repeat for several."),
    out: Path = typer.Option(..., "--out", help="Run folder for checkpoints and logs."),
    val_data: list[Path] = typer.Option(
        [], "--val-data", help="Held-out root(s); default: 10% of the tours."
    ),
    steps: int = typer.Option(2000, min=1, help="Optimiser steps."),
    batch_size: int = typer.Option(4, min=1, help="Pairs per step (per process)."),
    lr: float = typer.Option(1e-4, help="Learning rate of the transformer and heads."),
    backbone_lr: float = typer.Option(1e-5, help="Learning rate of the backbone."),
    val_every: int = typer.Option(500, min=1, help="Steps between validations."),
    val_pairs: int = typer.Option(64, min=1, help="Held-out pairs per validation."),
    model: str | None = typer.Option(
        None, help='Model config overrides as JSON, e.g. \'{"backbone": "resnet50"}\'.'
    ),
    workers: int = typer.Option(1, min=0, help="Data-loading processes."),
    threads: int = typer.Option(0, min=0, help="Torch threads (0: default)."),
    seed: int = typer.Option(0, help="Random seed."),
    no_augment: bool = typer.Option(False, "--no-augment", help="Turn augmentation off."),
    no_cycle: bool = typer.Option(False, "--no-cycle", help="Turn the cycle-consistency losses off."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out."),
) -> None:
    """Train GPR-Net (also under `torchrun --nproc_per_node K -m gprcli.train ...`)."""
    from gprcli.train import TrainConfig, train

    try:
        overrides = json.loads(model) if model else {}
        if not isinstance(overrides, dict):
            raise InputError("--model must be a JSON object")
    except json.JSONDecodeError as err:
        fail(InputError(f"--model is not valid JSON: {err}"))
    config = TrainConfig(
        data=tuple(str(d) for d in data),
        out=str(out),
        val_data=tuple(str(d) for d in val_data),
        model=overrides,
        steps=steps,
        batch_size=batch_size,
        lr=lr,
        backbone_lr=backbone_lr,
        val_every=val_every,
        val_pairs=val_pairs,
        augment=not no_augment,
        cycle=not no_cycle,
        workers=workers,
        threads=threads,
        seed=seed,
    )
    try:
        with progress_bar("train", steps) as advance:
            last = {"step": 0}

            def on_step(step: int, terms: dict) -> None:
                advance(step - last["step"])
                last["step"] = step

            best = train(config, on_step, resume=resume)
        console.print(f"best checkpoint: {best}")
    except GprError as err:
        fail(err)


def run() -> None:  # pragma: no cover - console entry point alias
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
