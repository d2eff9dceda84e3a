"""The `gpr` command line: argument parsing and printing only; each command calls one library function."""

from __future__ import annotations

import collections
import contextlib
import json
import logging
import os
import sys
from pathlib import Path

import rich.markup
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
from shapely.geometry import Polygon

from gprcli import __version__
from gprcli.atomic import check_output_path, write_text
from gprcli.errors import GprError, InputError
from gprcli.export.walls import DEFAULT_WALL_THICKNESS_M
from gprcli.layout import POLYGONS, LayoutConfig
from gprcli.metrics import AGGREGATE_KEYS

DEFAULT_LAYOUT = LayoutConfig().polygon  # the library's default: "walls"
LAYOUT_HELP = ("Polygon per view: walls (straight walls meeting at corners, the default), manhattan (all walls "
               "perpendicular) or raw (the per-column outline, for research).")
REFINE_OPTION = typer.Option(
    True, help="Refine the network's output with the images: floor boundaries on image edges, rotation on wall "
    "directions, translation direction on SIFT matches."
)
MIN_CONFIDENCE_OPTION = typer.Option(
    None, "--min-confidence", min=0.0, max=1.0,
    help="auto and sift: a pose whose confidence is below this fails (default: the verifier's calibrated threshold).",
)
METHOD_OPTION = typer.Option(
    "auto", help="auto (pose hypotheses from the wall directions, SIFT and the network, chosen by the image "
    "evidence), sift (the same on image evidence alone) or gprnet (the network, refined with the images)."
)
RUNTIME_OPTION = typer.Option(
    "auto", help="Where the networks run: auto (ONNX Runtime where it is installed, else torch), onnx or torch."
)

OUTPUT_OPTION_HELP = "Mesh file (.obj, .glb or .ply), or an IFC model (.ifc) in its place."
IFC_OPTION = typer.Option(
    None, "--ifc", help='Also write an IFC model (storey, space, one wall per plan wall) here; needs '
    'IfcOpenShell: pip install "gprcli[ifc]".',
)
WALL_THICKNESS_OPTION = typer.Option(
    DEFAULT_WALL_THICKNESS_M, "--wall-thickness", min=0.001,
    help="Thickness of the IFC model's walls in metres, outside the room's outline.",
)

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
    logging.getLogger("ezdxf").setLevel(logging.WARNING)  # its document set-up chatter is not news


def fail(error: GprError) -> None:
    """Print one clear line for a domain error and exit: 2 for bad input, 1 otherwise."""
    # The message is text, not Rich markup: `pip install "gprcli[ifc]"` or a file named a[1].jpg stay whole.
    console.print(f"[bold red]error:[/] {rich.markup.escape(str(error))}", highlight=False, soft_wrap=True)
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


def _check_outputs(*paths: str | os.PathLike | None) -> None:
    """Fail before any long work when an output path cannot be written (a directory, say); None: no file."""
    for path in paths:
        if path is not None:
            check_output_path(path)


def _layout_config(layout: str) -> LayoutConfig:
    if layout not in POLYGONS:
        raise InputError(f"--layout must be {', '.join(POLYGONS)}, got {layout!r}")
    return LayoutConfig(polygon=layout)


@app.command("eval")
def eval_command(
    zind: Path = typer.Option(..., "--zind", help="ZInD root: one tour folder or a folder of tours."),
    method: str = typer.Option(
        "auto", help="auto (the default), gprnet, sift or oracle (ground-truth targets through the same chain)."
    ),
    split: str | None = typer.Option(None, help="train, val or test (needs zind_partition.json)."),
    limit: int | None = typer.Option(None, min=1, help="Evaluate at most this many pairs."),
    weights: Path | None = typer.Option(None, help="Checkpoint (default: the shipped weights)."),
    columns: int = typer.Option(256, min=8, help="Columns of the oracle's targets."),
    layout: str = typer.Option(DEFAULT_LAYOUT, help=LAYOUT_HELP),
    refine: bool = REFINE_OPTION,
    require_images: bool = typer.Option(
        True,
        help="Skip panoramas without an image (the protocol). --no-require-images lets oracle use every pair.",
    ),
    report: Path | None = typer.Option(None, help="Write the aggregate figures as JSON here."),
    csv_path: Path | None = typer.Option(
        None, "--csv", help="Write per-pair results as CSV here, each pair as it is scored."),
    resume: bool = typer.Option(
        False, help="Go on from the pairs already in the --csv file (an interrupted run's) instead of "
                    "starting again; the summary covers them all."),
    min_confidence: float | None = MIN_CONFIDENCE_OPTION,
    runtime: str = RUNTIME_OPTION,
) -> None:
    """Score a registration method on ZInD pairs (R/T-mAA, errors, 2D/3D IoU, delta_1), and how many pairs
    it answers and how many answers are right at each confidence threshold from ``--min-confidence`` up."""
    from gprcli.data.zind import find_pairs, load_root
    from gprcli.evaluate import CsvLog, evaluate, json_safe, read_csv
    from gprcli.metrics import aggregate, answering_by_kind

    try:
        if method != "oracle" and not require_images:
            raise InputError("--no-require-images only makes sense with --method oracle")
        if resume and csv_path is None:
            raise InputError("--resume needs --csv: the file of the pairs already scored")
        _check_outputs(report, csv_path)
        panos = load_root(zind, split=split, require_images=require_images)
        pairs = find_pairs(panos)
        found = len(pairs)
        if limit is not None:
            pairs = pairs[:limit]
        if not pairs:
            raise InputError(f"{zind}: no pairs to evaluate ({len(panos)} usable panoramas)")
        order = {p.key: n for n, p in enumerate(pairs)}
        done = []
        if resume and csv_path.exists():  # the earlier run's pairs that this run asks for
            done = [r for r in read_csv(csv_path) if r.key in order]
        finished = {r.key for r in done}
        todo = [p for p in pairs if p.key not in finished]
        console.print(f"{found} pairs found in {len(panos)} panoramas; evaluating {len(pairs)} with {method}"
                      + (f" ({len(done)} already in {csv_path})" if resume else ""))
        verifier = _verifier_config(min_confidence)
        with contextlib.ExitStack() as stack:
            log = stack.enter_context(CsvLog(csv_path, done)) if csv_path is not None else None
            advance = stack.enter_context(progress_bar(f"eval {method}", len(pairs)))
            advance(len(done))
            try:
                results = evaluate(todo, method, weights, columns, _layout_config(layout), progress=advance,
                                   refine=refine, verifier_config=verifier, runtime=runtime,
                                   on_result=None if log is None else log.add)
            except KeyboardInterrupt:
                if log is None:
                    raise
                console.print(f"interrupted: {log.count} of {len(pairs)} pairs are in {csv_path}; the same "
                              "command with --resume goes on from them")
                raise typer.Exit(130) from None
        results = sorted(done + results, key=lambda r: order[r.key])
        summary = aggregate(results)
        lowest = verifier.min_confidence if method in ("auto", "sift") else 0.0
        thresholds = [t for t in sorted({lowest, *(x / 10 for x in range(5, 10))}) if t >= lowest]
        summary["answering"] = answering_by_kind(results, thresholds)
        summary.update(method=method, root=str(zind), split=split, pairs_found=found, layout=layout,
                       refine=refine)
        skipped = found - len(pairs)
        _print_summary(summary, results, skipped)
        if report is not None:
            write_text(report, json.dumps(json_safe(summary), indent=2) + "\n")
            console.print(f"report written to {report}")
        if csv_path is not None:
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
    answers = Table(title="answered and right (rotation and direction within 10 deg) by confidence", show_header=True)
    for name in ("min confidence", "pairs", "answered", "right", "right share"):
        answers.add_column(name, justify="right")
    for threshold, kinds in summary["answering"].items():
        for kind, row in kinds.items():
            share = f"{row['right'] / row['answered']:.3f}" if row["answered"] else "-"
            answers.add_row(threshold if kind == "all" else "", f"{row['pairs']} {kind}", str(row["answered"]),
                            str(row["right"]), share)
    Console().print(answers)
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
    train_backbone: bool = typer.Option(
        False, "--train-backbone", help="Fine-tune the backbone (default: frozen, its feature maps cached)."
    ),
    backbone_blocks: int = typer.Option(
        0, min=0, help="Train the frozen backbone's last N blocks after all, on cached maps of the blocks "
        "before them (--backbone-lr; at most 4 for Lite0).",
    ),
    warmup: int = typer.Option(100, min=0, help="Steps of linear learning-rate warm-up."),
    schedule: str = typer.Option("constant", help="Learning rate after the warm-up: constant or cosine."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out."),
    init: Path | None = typer.Option(
        None, "--init", help="Start from this checkpoint's weights (fresh optimiser and step count)."
    ),
    train_columns: int = typer.Option(
        0, min=0, help="Columns per view the losses use in each step, drawn at random (0: all)."
    ),
    train_only: list[str] | None = typer.Option(
        None, "--train-only", help="Train only this part of the network (e.g. boundary_head, or a dotted path "
        "such as backbone.trunk._blocks.15 with --train-backbone); repeat for several."
    ),
    feature_cache: Path | None = typer.Option(
        None, "--feature-cache", help="Folder that keeps the frozen backbone's feature maps between runs."
    ),
) -> None:
    """Train GPR-Net (also under `torchrun --nproc_per_node K -m gprcli.train ...`)."""
    from gprcli.runtime import require_torch

    try:
        require_torch("gpr train")
    except GprError as err:
        fail(err)
    from gprcli.train import TrainConfig, train

    try:
        overrides = json.loads(model) if model else {}
        if not isinstance(overrides, dict):
            raise InputError("--model must be a JSON object")
    except json.JSONDecodeError as err:
        fail(InputError(f"--model is not valid JSON: {err}"))
    try:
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
            freeze_backbone=not train_backbone,
            backbone_blocks=backbone_blocks,
            warmup=warmup,
            schedule=schedule,
            train_columns=train_columns,
            feature_cache=str(feature_cache) if feature_cache else "",
            init=str(init) if init else "",
            train_only=tuple(train_only or ()),
        )
    except GprError as err:
        fail(err)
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


def _parse_size(size: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in size.lower().split("x"))
    except ValueError:
        raise InputError(f"--size must look like 1024x512, got {size!r}") from None
    return w, h


@app.command("synth")
def synth_command(
    out: Path = typer.Argument(..., help="Output folder; one ZInD-format tour folder per tour."),
    tours: int = typer.Option(10, "--tours", min=1, help="Number of tours (one room each)."),
    seed: int = typer.Option(0, "--seed", help="Data set seed: the same seed gives the same bytes."),
    size: str = typer.Option("1024x512", "--size", help="Panorama size WxH (W = 2 H)."),
    workers: int = typer.Option(1, "--workers", min=1, help="Processes (the output does not depend on it)."),
    world: str = typer.Option(
        "rooms",
        "--world",
        help="rooms: one room per tour, painted doors (what the shipped weights were trained on); "
        "homes: rooms joined by see-through doors and openings, closets, hallways, rooms up to ~10 m.",
    ),
) -> None:
    """Render synthetic rooms as ZInD-format tours (zind_data.json + panos/*.jpg)."""
    from gprcli.data.synth import synthesize

    try:
        with progress_bar("synth", tours) as advance:
            folders = synthesize(out, tours, seed, _parse_size(size), workers, progress=advance, world=world)
        console.print(f"{len(folders)} tours written to {out}")
    except GprError as err:
        fail(err)


EXIT_INPUT = 2
EXIT_FAILED = 3


def _verifier_config(min_confidence: float | None):
    """The verifier's settings with ``--min-confidence`` where given, else its calibrated default."""
    from gprcli.registration.verifier import VerifierConfig

    return VerifierConfig() if min_confidence is None else VerifierConfig(min_confidence=min_confidence)


def _estimator(method: str, weights: Path | None, layout: str, refine: bool = True,
               min_confidence: float | None = None, runtime: str = "auto"):
    from gprcli.estimate import Estimator

    return Estimator(method, weights, _layout_config(layout), refine=refine,
                     verifier_config=_verifier_config(min_confidence), runtime=runtime)


@app.command("register")
def register_command(
    a: Path = typer.Argument(..., help="Panorama A (the reference frame)."),
    b: Path = typer.Argument(..., help="Panorama B."),
    output: Path | None = typer.Option(None, "-o", "--output", help="Write the pose JSON here."),
    method: str = METHOD_OPTION,
    weights: Path | None = typer.Option(None, help="Checkpoint (default: the shipped weights)."),
    camera_height: float = typer.Option(1.6, "--camera-height", min=0.01, help="Camera height in metres."),
    layout: str = typer.Option(DEFAULT_LAYOUT, help=LAYOUT_HELP),
    refine: bool = REFINE_OPTION,
    min_confidence: float | None = MIN_CONFIDENCE_OPTION,
    runtime: str = RUNTIME_OPTION,
) -> None:
    """Relative pose of B in A's frame: rotation, translation, inliers and confidence."""
    from gprcli.export.pose_json import pose_document, write_pose_json
    from gprcli.pipeline import register_files

    try:
        _check_outputs(output)
        estimate = register_files(a, b, _estimator(method, weights, layout, refine, min_confidence, runtime))
        reg = estimate.registration
        doc = pose_document(reg, str(a), str(b), camera_height)
        if output is not None:
            write_pose_json(reg, output, str(a), str(b), camera_height)
    except GprError as err:
        fail(err)
    if not reg.ok:
        typer.echo(f"registration failed: {reg.reason}")
        if output is not None:
            typer.echo(f"pose written to {output} (status: failed)")
        raise typer.Exit(EXIT_FAILED)
    tx, tz = reg.a_from_b.translation
    chosen = (f": rotation from {doc['rotation_from']}, translation from {doc['translation_from']}"
              if "rotation_from" in doc else "")
    typer.echo(f"B in A's frame ({method}{chosen}):")
    typer.echo(f"  rotation     {reg.a_from_b.rotation_deg:8.2f} deg")
    if doc["translation_scale_known"]:
        mx, mz = doc["translation_m"]
        typer.echo(
            f"  translation  X {tx:+.3f}  Z {tz:+.3f} camera heights  =  X {mx:+.2f} m  Z {mz:+.2f} m "
            f"(camera height {camera_height:g} m)"
        )
    else:
        typer.echo(f"  translation  direction X {tx:+.3f}  Z {tz:+.3f} (length unknown)")
    typer.echo(f"  inliers      {reg.inliers} of {reg.correspondences}")
    typer.echo(f"  confidence   {reg.confidence:.2f}")
    if output is not None:
        typer.echo(f"pose written to {output}")


def _side_file(option: str | None, enabled: bool) -> str | bool | None:
    if not enabled:
        return None
    return option if option else True


@app.command("reconstruct")
def reconstruct_command(
    images: list[Path] = typer.Argument(
        ..., help="Two or more panoramas of one room; the first is the reference."
    ),
    output: Path = typer.Option(..., "-o", "--output", help=OUTPUT_OPTION_HELP),
    method: str = METHOD_OPTION,
    weights: Path | None = typer.Option(None, help="Checkpoint (default: the shipped weights)."),
    camera_height: float | None = typer.Option(
        None,
        "--camera-height",
        min=0.01,
        help="Camera height in metres (default 1.6 m, stated in the files).",
    ),
    layout: str = typer.Option(DEFAULT_LAYOUT, help=LAYOUT_HELP),
    refine: bool = REFINE_OPTION,
    min_confidence: float | None = MIN_CONFIDENCE_OPTION,
    svg: str | None = typer.Option(None, help="SVG plan path (default: beside the mesh)."),
    dxf: str | None = typer.Option(None, help="DXF plan path (default: beside the mesh)."),
    json_path: str | None = typer.Option(None, "--json", help="Room JSON path (default: beside the mesh)."),
    no_svg: bool = typer.Option(False, "--no-svg", help="Do not write the SVG plan."),
    no_dxf: bool = typer.Option(False, "--no-dxf", help="Do not write the DXF plan."),
    no_json: bool = typer.Option(False, "--no-json", help="Do not write the room JSON."),
    preview: Path | None = typer.Option(None, help="Draw boundaries and the fused plan into this PNG."),
    ifc: Path | None = IFC_OPTION,
    wall_thickness: float = WALL_THICKNESS_OPTION,
    partial: bool = typer.Option(
        False, "--partial",
        help="Where some panoramas cannot be registered, build the plan from those that can (the first and "
             "at least one other) and name the others, instead of failing.",
    ),
    all_pairs: bool = typer.Option(
        False, "--all-pairs",
        help="Register every pair of panoramas, not only the likeliest until every view is placed.",
    ),
    runtime: str = RUNTIME_OPTION,
) -> None:
    """Register every panorama to the first, fuse the layouts and write mesh, SVG, DXF and JSON (and IFC)."""
    from gprcli.export import check_formats, load_writers_in_background, side_file_path, write_all
    from gprcli.pipeline import reconstruct_files

    try:
        if len(images) < 2:
            raise InputError("reconstruct needs at least two panoramas (use `gpr layout` for one)")
        check_formats(output, ifc)
        load_writers_in_background()
        sides = {".svg": _side_file(svg, not no_svg), ".dxf": _side_file(dxf, not no_dxf),
                 ".json": _side_file(json_path, not no_json)}
        _check_outputs(output, preview, ifc,
                       *(side_file_path(o, output, suffix) for suffix, o in sides.items()))
        estimator = _estimator(method, weights, layout, refine, min_confidence, runtime)
        with progress_bar("registering pairs", len(images) * (len(images) - 1) // 2) as advance:
            result = reconstruct_files(images, estimator, camera_height, progress=advance, partial=partial,
                                       pairs="all" if all_pairs else "ranked")
        view_names = [p.name for p in images]
        if result.unregistered:
            why = "; ".join(_why_unregistered(k, images, result) for k in result.unregistered)
            if result.plan is None:
                typer.echo(f"registration failed for {why}")
                if preview is not None:  # the boundaries and the registered views, to see what went wrong
                    typer.echo(f"wrote {_write_preview(preview, estimator, images, result)}")
                raise typer.Exit(EXIT_FAILED)
            typer.echo(f"left out, not registered: {why}")
        plan = result.plan
        extra = {
            "method": method,
            "registrations": [
                {
                    "parent": view_names[p],
                    "child": view_names[c],
                    "inliers": r.inliers,
                    "confidence": r.confidence,
                }
                for p, c, r in result.edges
            ],
        }
        if result.unregistered:
            extra["left_out"] = [view_names[i] for i in result.unregistered]
        written = write_all(
            plan,
            output,
            svg=sides[".svg"],
            dxf=sides[".dxf"],
            json=sides[".json"],
            extra=extra,
            ifc=ifc,
            wall_thickness=wall_thickness,
        )
        if preview is not None:
            written.append(_write_preview(preview, estimator, images, result))
    except GprError as err:
        fail(err)
    _print_plan(plan, result.edges, view_names)
    for path in written:
        typer.echo(f"wrote {path}")


def _why_unregistered(k: int, images: list[Path], result) -> str:
    """One view that no pair placed: its name, how many of its pairs were tried and registered, and why the
    first that failed did."""
    mine = [e.registration for pair, e in result.estimates.items() if k in pair]
    failed = [r.reason for r in mine if not r.ok]
    registered = len(mine) - len(failed)
    status = "none registered" if not registered else f"{registered} registered, none with the placed views"
    first = f"; the first that failed: {failed[0]}" if failed else ""
    return f"{images[k]} ({len(mine)} of its pairs tried, {status}{first})"


def _write_preview(path: Path, estimator, images: list[Path], result) -> Path:
    """The reconstruction's preview PNG (:func:`gprcli.visualize.reconstruction_figure`), views named by
    their file names."""
    from gprcli.visualize import reconstruction_figure, write_png

    full = [estimator.read(p) for p in images]
    return write_png(path, reconstruction_figure(full, result, [p.name for p in images]))


def _print_plan(plan, edges, view_names: list[str] | None = None) -> None:
    scale = plan.camera_height_m
    note = "" if plan.camera_height_known else " (default camera height 1.6 m)"
    for name, pose in zip(plan.names, plan.poses, strict=True):
        tx, tz = pose.translation
        typer.echo(
            f"  {name}: rotation {pose.rotation_deg:7.2f} deg, position X {tx * scale:+.2f} m "
            f"Z {tz * scale:+.2f} m"
        )
    names = plan.names if view_names is None else view_names  # edges index the views given
    for parent, child, reg in edges:
        typer.echo(
            f"  {names[child]} -> {names[parent]}: {reg.inliers} inliers, "
            f"confidence {reg.confidence:.2f}"
        )
    area = float(Polygon(plan.polygon).area) * scale**2
    typer.echo(f"room: {area:.1f} m^2, floor to ceiling {plan.height * scale:.2f} m{note}")


@app.command("layout")
def layout_command(
    image: Path = typer.Argument(..., help="One panorama."),
    output: Path = typer.Option(..., "-o", "--output", help=OUTPUT_OPTION_HELP),
    weights: Path | None = typer.Option(None, help="Checkpoint (default: the shipped weights)."),
    camera_height: float | None = typer.Option(
        None, "--camera-height", min=0.01, help="Camera height in metres."
    ),
    layout: str = typer.Option(DEFAULT_LAYOUT, help=LAYOUT_HELP),
    refine: bool = typer.Option(True, help="Refine the floor boundary on the image's edges."),
    preview: Path | None = typer.Option(None, help="Draw the room's outline on the panorama and its plan "
                                        "into this PNG."),
    ifc: Path | None = IFC_OPTION,
    wall_thickness: float = WALL_THICKNESS_OPTION,
    runtime: str = RUNTIME_OPTION,
) -> None:
    """The room seen from one panorama: mesh, SVG, DXF and JSON (and IFC)."""
    from gprcli.export import check_formats, side_file_path, write_all
    from gprcli.pipeline import layout_file

    try:
        check_formats(output, ifc)
        _check_outputs(output, preview, ifc,
                       *(side_file_path(True, output, suffix) for suffix in (".svg", ".dxf", ".json")))
        estimator = _estimator("gprnet", weights, layout, refine, runtime=runtime)
        plan = layout_file(image, estimator, camera_height)
        written = write_all(plan, output, ifc=ifc, wall_thickness=wall_thickness)
        if preview is not None:
            from gprcli.visualize import layout_figure, write_png

            written.append(write_png(preview, layout_figure(estimator.read(image), plan)))
    except GprError as err:
        fail(err)
    _print_plan(plan, [])
    for path in written:
        typer.echo(f"wrote {path}")


@app.command("inspect")
def inspect_command(
    zind: Path = typer.Option(..., "--zind", help="ZInD root (a tour folder or a folder of tours)."),
    output: Path = typer.Option(..., "-o", "--output", help="PNG to write."),
    pair: str | None = typer.Option(
        None, help="Pair key (e.g. 000/floor_01/pano_14--pano_15); default the first."
    ),
    columns: int = typer.Option(256, min=8, help="Columns of the GT targets."),
    samples: int = typer.Option(12, min=0, help="Correspondence lines to draw."),
) -> None:
    """Draw a pair's GT boundaries, sample correspondences, covisible spans and plan into one PNG."""
    from gprcli.data.zind import find_pairs, load_root
    from gprcli.visualize import inspect_pair

    try:
        pairs = find_pairs(load_root(zind))
        if not pairs:
            raise InputError(f"{zind}: no pairs with images")
        chosen = pairs[0] if pair is None else next((p for p in pairs if p.key == pair), None)
        if chosen is None:
            keys = ", ".join(p.key for p in pairs[:5])
            raise InputError(f"no pair {pair!r} in {zind} (e.g. {keys})")
        _check_outputs(output)
        inspect_pair(chosen, output, columns=columns, samples=samples)
    except GprError as err:
        fail(err)
    typer.echo(f"{chosen.key}: wrote {output}")


def run() -> None:  # pragma: no cover - console entry point alias
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
