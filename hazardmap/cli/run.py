"""``hazardmap run`` and ``hazardmap validate``: argparse and printing only."""

from __future__ import annotations

import argparse
import logging
import tomllib
from pathlib import Path

from hazardmap.cli.common import frozen_imports, say
from hazardmap.exceptions import WorkflowError
from hazardmap.io.small_file import MAX_WORKFLOW_BYTES, read_small_file

log = logging.getLogger("hazardmap")

#: Smallest block side of a chunked run (cells): smaller blocks make a run many times slower.
MIN_CHUNK_SIZE = 256


def chunk_size(text: str) -> int:
    """argparse type of ``--chunk-size``: 0 (in memory) or at least :data:`MIN_CHUNK_SIZE`."""
    try:
        cells = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of cells") from None
    if cells != 0 and cells < MIN_CHUNK_SIZE:
        raise argparse.ArgumentTypeError(
            f"{cells} cells per block side is below the minimum of {MIN_CHUNK_SIZE} "
            "(0 runs in memory)"
        )
    return cells


def _chunks(args: argparse.Namespace) -> int | None:
    """The block size from ``--chunk-size`` or its deprecated alias ``--chunks``."""
    given: int | None = args.chunk_size
    alias: int | None = args.chunks_alias
    if alias is None:
        return given
    log.warning("--chunks is deprecated; use --chunk-size CELLS (cells per block side)")
    if given is not None and given != alias:
        raise WorkflowError("give --chunk-size only (--chunks is its deprecated alias)")
    return alias


def _asks_model_layers(workflow: Path) -> bool:
    """Whether the workflow file asks for every layer (``[output] layers = "all"``: the
    weak-layer model layers too), from a quick look before the stack is imported; False if
    it cannot be read or parsed (the workflow loader then says why)."""
    try:
        output = tomllib.loads(read_small_file(workflow, MAX_WORKFLOW_BYTES).decode()).get("output")
    except (OSError, ValueError, RecursionError):  # ValueError: too large, TOML and UTF-8 errors
        return False
    return isinstance(output, dict) and output.get("layers") == "all"


def cmd_run(args: argparse.Namespace) -> int:
    """Run a workflow file and print the class areas per scenario.

    Issue 13, session 13: a run that makes the model layers needs the fixed-point table
    (:func:`hazardmap.kernels.fold.prepare_fixed_points`); its thread is started as soon as
    numpy and numba are imported, and builds it without the GIL on the core the rest of the
    imports (one core, ~1 s) leave idle.
    """
    from dataclasses import replace

    with frozen_imports():
        if _asks_model_layers(args.workflow):
            from hazardmap.kernels.fold import prepare_fixed_points

            prepare_fixed_points()
        from hazardmap.pipeline import run_workflow
        from hazardmap.workflow import load_workflow

    chunks = _chunks(args)
    wf = load_workflow(args.workflow)
    if args.memory_gb is not None:
        wf = replace(wf, output=replace(wf.output, memory_gb=args.memory_gb))
    result = run_workflow(
        wf,
        out=args.out,
        overwrite=args.overwrite or None,
        chunks=chunks,
        scheduler=args.scheduler,
    )
    for name, s in result.summary["scenarios"].items():
        areas = ", ".join(f"{k} {v / 1e4:.2f} ha" for k, v in s["area_m2"].items())
        say(args, f"{name}: {areas}")
    say(args, f"outputs in {result.out_dir} ({result.seconds:.1f} s)")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    """Check a workflow and its inputs; print what it maps (the scenarios, or the time steps
    of a depth time series and their first/last time) and the DEM size as cols x rows (like
    gdalinfo)."""
    with frozen_imports():
        from hazardmap.pipeline import check_formats, load_dem, scenario_inputs
        from hazardmap.series_run import describe_steps
        from hazardmap.workflow import load_workflow

    wf = load_workflow(args.workflow)
    dem = load_dem(wf)
    check_formats(wf, dem)
    scenario_inputs(wf, dem)
    rows, cols = dem.shape
    say(
        args,
        f"{args.workflow}: OK ({describe_steps(wf)}, DEM {cols} x {rows} cells, cols x rows)",
    )
    return 0


def add_parsers(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], parent: argparse.ArgumentParser
) -> None:
    """Add the ``run`` and ``validate`` subcommands."""
    run = sub.add_parser(
        "run",
        parents=[parent],
        help="run a workflow file",
        epilog="example: hazardmap run workflows/demo.toml --overwrite",
    )
    run.add_argument("workflow", type=Path, help="workflow TOML file")
    run.add_argument("--out", type=Path, help="output directory (default: [output] dir)")
    run.add_argument("--overwrite", action="store_true", help="replace an existing output")
    run.add_argument(
        "--chunk-size",
        type=chunk_size,
        metavar="CELLS",
        help=f"run chunked on dask in blocks of CELLS x CELLS cells (at least {MIN_CHUNK_SIZE}; "
        "0: in memory; default: automatic above 64 million cells or the memory budget)",
    )
    run.add_argument(
        "--chunks",
        dest="chunks_alias",
        type=chunk_size,
        metavar="CELLS",
        help="deprecated alias of --chunk-size",
    )
    run.add_argument(
        "--memory-gb",
        type=float,
        metavar="GB",
        help="memory budget: run chunked when the in-memory run would need more",
    )
    run.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing dask.distributed cluster, e.g. tcp://10.0.0.5:8786",
    )
    run.set_defaults(func=cmd_run)

    val = sub.add_parser(
        "validate",
        parents=[parent],
        help="check a workflow and its inputs, write nothing",
        epilog="example: hazardmap validate workflows/demo.toml",
    )
    val.add_argument("workflow", type=Path)
    val.set_defaults(func=cmd_validate)
