"""Command-line interface: ``hazardmap run|synth|validate|template|model``.

The CLI decides what reaches the screen (logging) and maps errors to exit codes
(see :mod:`hazardmap.exceptions`): 2 workflow/usage, 3 input data, 4 output, 1 internal.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import NoReturn

from hazardmap import __version__
from hazardmap.exceptions import HazardmapError, OutputError

log = logging.getLogger("hazardmap")

EPILOG = """\
examples:
  hazardmap run workflows/demo.toml --out out/demo --overwrite
  hazardmap synth valley valley.tif --size 200 300 --cell-size-m 5 --slope-deg 35
  hazardmap validate workflows/demo.toml
  hazardmap compare out/demo/hazard.nc --base hs25 --against hs60
  hazardmap template > my_workflow.toml
  hazardmap model --depth-m 0.4 --slope-deg 35 --plot out/model
"""


def _cmd_run(args: argparse.Namespace) -> int:
    from hazardmap.pipeline import run_workflow
    from hazardmap.workflow import load_workflow

    wf = load_workflow(args.workflow)
    if args.memory_gb is not None:
        wf = replace(wf, output=replace(wf.output, memory_gb=args.memory_gb))
    result = run_workflow(
        wf,
        out=args.out,
        overwrite=args.overwrite or None,
        chunks=args.chunks,
        scheduler=args.scheduler,
    )
    for name, s in result.summary["scenarios"].items():
        areas = ", ".join(f"{k} {v / 1e4:.2f} ha" for k, v in s["area_m2"].items())
        print(f"{name}: {areas}")
    print(f"outputs in {result.out_dir} ({result.seconds:.1f} s)")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from hazardmap.pipeline import load_dem, scenario_inputs
    from hazardmap.workflow import load_workflow

    wf = load_workflow(args.workflow)
    dem = load_dem(wf)
    scenario_inputs(wf, dem)
    print(f"{args.workflow}: OK ({len(wf.scenarios)} scenarios, DEM {dem.shape[0]}x{dem.shape[1]})")
    return 0


def _cmd_synth(args: argparse.Namespace) -> int:
    from hazardmap.io.writers import write_geotiff
    from hazardmap.synthetic import synthetic_dem

    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise OutputError(f"{out} exists already; pass --overwrite to replace it")
    shape = (args.size[0], args.size[-1])
    dem = synthetic_dem(args.kind, shape, args.cell_size_m, args.slope_deg, args.aspect_deg)
    dem.attrs["long_name"] = "surface elevation"
    tmp = out.with_name(f".{out.name}.partial")
    try:
        write_geotiff(dem, tmp, {"source": str(dem.attrs["source"])})
        tmp.replace(out)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"cannot write {out} ({exc})") from exc
    print(f"wrote {out} ({shape[0]}x{shape[1]} cells of {args.cell_size_m} m)")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from hazardmap.compare_cli import compare_result

    out = compare_result(args.result, args.base, args.against, args.out, args.overwrite)
    print(f"comparison written to {out}")
    return 0


def _cmd_template(args: argparse.Namespace) -> int:
    from hazardmap.workflow import TEMPLATE

    sys.stdout.write(TEMPLATE)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``hazardmap`` command."""
    from hazardmap.synthetic import KINDS

    parser = argparse.ArgumentParser(
        prog="hazardmap",
        description="Slab-avalanche triggering hazard layers from a DEM and snow depths.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"hazardmap {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more messages")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="run a workflow file",
        epilog="example: hazardmap run workflows/demo.toml --overwrite",
    )
    run.add_argument("workflow", type=Path, help="workflow TOML file")
    run.add_argument("--out", type=Path, help="output directory (default: [output] dir)")
    run.add_argument("--overwrite", action="store_true", help="replace an existing output")
    run.add_argument(
        "--chunks",
        type=int,
        metavar="N",
        help="run chunked on dask in N x N blocks (0: in memory; default: automatic above "
        "64 million cells)",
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
    run.set_defaults(func=_cmd_run)

    val = sub.add_parser(
        "validate",
        help="check a workflow and its inputs, write nothing",
        epilog="example: hazardmap validate workflows/demo.toml",
    )
    val.add_argument("workflow", type=Path)
    val.set_defaults(func=_cmd_validate)

    syn = sub.add_parser(
        "synth",
        help="write a synthetic DEM GeoTIFF",
        epilog="example: hazardmap synth ridge ridge.tif --size 256",
    )
    syn.add_argument("kind", choices=KINDS)
    syn.add_argument("out", type=Path)
    syn.add_argument(
        "--size", type=int, nargs="+", default=[200], metavar="N", help="rows [cols] (default 200)"
    )
    syn.add_argument("--cell-size-m", type=float, default=5.0)
    syn.add_argument("--slope-deg", type=float, default=35.0)
    syn.add_argument("--aspect-deg", type=float, default=0.0)
    syn.add_argument("--overwrite", action="store_true")
    syn.set_defaults(func=_cmd_synth)

    cmp = sub.add_parser(
        "compare",
        help="compare two scenarios of an existing hazard.nc",
        epilog="example: hazardmap compare out/demo/hazard.nc --base hs25 --against hs60",
    )
    cmp.add_argument("result", type=Path, help="hazard.nc written by hazardmap run")
    cmp.add_argument("--base", required=True, help="base scenario A")
    cmp.add_argument("--against", required=True, help="scenario B compared with A")
    cmp.add_argument("--out", type=Path, help="output directory (default: beside the file)")
    cmp.add_argument("--overwrite", action="store_true")
    cmp.set_defaults(func=_cmd_compare)

    tpl = sub.add_parser("template", help="print a commented workflow template")
    tpl.set_defaults(func=_cmd_template)

    try:
        from hazardmap.model_report import add_model_parser
    except ImportError:  # the model report is optional until its module lands
        pass
    else:
        add_model_parser(sub)
    return parser


def _raise_interrupt(*_: object) -> NoReturn:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hazardmap`` console script; returns the exit code."""
    if threading.current_thread() is threading.main_thread():
        # SIGTERM (e.g. a batch system's kill) cleans up like Ctrl-C: no partial output
        signal.signal(signal.SIGTERM, _raise_interrupt)
    parser = build_parser()
    args = parser.parse_args(argv)
    level = (
        logging.ERROR
        if args.quiet
        else (
            logging.DEBUG if args.verbose > 1 else logging.INFO if args.verbose else logging.WARNING
        )
    )
    if args.quiet:
        os.environ["TQDM_DISABLE"] = "1"  # tqdm reads its defaults from TQDM_* variables
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except HazardmapError as exc:
        if args.debug:
            raise
        print(f"hazardmap: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("hazardmap: interrupted; no partial output left", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
