"""The ``hazardmap`` command: parser assembly, logging set-up and the one mapping of errors
to exit codes (see :mod:`hazardmap.exceptions`): 2 workflow/usage, 3 input data or resource
(also any ``MemoryError``), 4 output, 130 interrupted, 1 internal.

Building the parser imports no numerical library: ``hazardmap --help`` stays fast, and each
command imports what it needs when it runs.
"""

from __future__ import annotations

import argparse
import atexit
import logging
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import NoReturn

from hazardmap.cli import compare, model, run, synth
from hazardmap.cli.common import global_options
from hazardmap.exceptions import HazardmapError, ResourceError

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


class _VersionAction(argparse.Action):
    """``--version``: reads the installed version only when asked (it costs ~20 ms)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, help="print the version and exit")

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: object,
        option_string: str | None = None,
    ) -> None:
        import hazardmap

        print(f"hazardmap {hazardmap.__version__}")
        parser.exit()


def _cmd_template(args: argparse.Namespace) -> int:
    from hazardmap.workflow import TEMPLATE

    sys.stdout.write(TEMPLATE)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``hazardmap`` command (imports no numerical library)."""
    parser = argparse.ArgumentParser(
        prog="hazardmap",
        description="Slab-avalanche triggering hazard layers from a DEM and snow depths.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[global_options(None)],
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parent = global_options(argparse.SUPPRESS)  # -q/-v/--debug also after the subcommand
    run.add_parsers(sub, parent)
    synth.add_parser(sub, parent)
    compare.add_parser(sub, parent)
    tpl = sub.add_parser("template", parents=[parent], help="print a commented workflow template")
    tpl.set_defaults(func=_cmd_template)
    model.add_parser(sub, parent)
    return parser


def _raise_interrupt(*_: object) -> NoReturn:
    raise KeyboardInterrupt


class _ConsoleFilter(logging.Filter):
    """What reaches the terminal: records at the chosen level, and the one-line step
    timings (``hazardmap.progress``) when stderr is not a terminal (cron, CI logs)."""

    def __init__(self, level: int, progress: bool) -> None:
        super().__init__()
        self.level, self.progress = level, progress

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno >= self.level:
            return True
        return self.progress and record.name == "hazardmap.progress"


def _set_up_logging(args: argparse.Namespace) -> None:
    if args.quiet:
        level = logging.ERROR
        os.environ["TQDM_DISABLE"] = "1"  # tqdm reads its defaults from TQDM_* variables
    elif args.verbose > 1:
        level = logging.DEBUG
    else:
        level = logging.INFO if args.verbose else logging.WARNING
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    progress = not args.quiet and not sys.stderr.isatty()
    handler.addFilter(_ConsoleFilter(level, progress))
    logging.basicConfig(level=logging.WARNING, handlers=[handler])  # no-op if configured
    # hazardmap's own messages always reach the run log (hazardmap.log); the console
    # filter above decides what is printed
    logging.getLogger("hazardmap").setLevel(min(level, logging.INFO))
    # GDAL's notes through rasterio ("PhotometricInterpretation ...") only with -vv
    logging.getLogger("rasterio").setLevel(level if args.verbose > 1 else logging.WARNING)


def _memory_message(exc: MemoryError) -> str:
    detail = str(exc) or "the system refused an allocation"
    return (
        f"not enough memory for this run ({detail}); use --memory-gb GB to set the budget "
        "(the run then goes chunked) or --chunk-size CELLS for smaller blocks, or a smaller "
        "DEM or fewer scenarios"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hazardmap`` console script; returns the exit code."""
    if threading.current_thread() is threading.main_thread():
        # SIGTERM (e.g. a batch system's kill) cleans up like Ctrl-C: no partial output
        signal.signal(signal.SIGTERM, _raise_interrupt)
    args = build_parser().parse_args(argv)
    _set_up_logging(args)
    try:
        return int(args.func(args))
    except HazardmapError as exc:
        if args.debug:
            raise
        print(f"hazardmap: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except MemoryError as exc:
        if args.debug:
            raise
        print(f"hazardmap: error: {_memory_message(exc)}", file=sys.stderr)
        return ResourceError.exit_code
    except KeyboardInterrupt:
        print("hazardmap: interrupted; no partial output left", file=sys.stderr)
        return 130


def _names_scheduler(arg: str) -> bool:
    """Whether a command-line word is ``--scheduler`` (or an abbreviation argparse takes)."""
    option = arg.split("=", 1)[0]
    return len(option) > 2 and "--scheduler".startswith(option)


def console_main() -> NoReturn:
    """The ``hazardmap`` console script and ``python -m hazardmap.cli``: :func:`main`, then
    a quick exit (issue 13, session 7).

    When main returns, the outputs are written and committed. Python's teardown of the
    numerical stack (every module, the heap) would then take 0.4–1 s more: 0.45 s after a
    DEM read, ~1 s after the 8192² standard job. The exit handlers still run (the temporary
    VRT and series directories, logging), the standard streams are flushed, and the process
    ends with ``os._exit``. A thread other than daemons still alive, ``-X dev`` or coverage
    measuring subprocesses keep the full teardown.

    boto3 is kept out of the process (session 10): rasterio imports it, when installed, only
    for S3 sessions, which a run never opens (inputs are local files, no network), and the
    import cost 0.07-0.2 s of every run's start. So is dask.distributed (session 11) unless
    the command line names a scheduler (``--scheduler``): xarray's ``to_netcdf`` asks dask
    for the current scheduler, and dask imports distributed to look for a client (0.3 s,
    holding the GIL in a writer thread), which a process that never connects has not. And
    cffi (session 11): numba's first compiled call imports it, and its C parser pycparser
    (0.12 s), to type cffi functions, which no kernel here calls. And OpenBLAS runs one
    thread (session 12; ``OPENBLAS_NUM_THREADS`` set by the user wins): no kernel here calls
    a BLAS routine worth threads, while numpy's and scipy's OpenBLAS each start a worker
    per core when loaded, which spins before it sleeps (~0.3 s of the demo's CPU).
    """
    sys.modules.setdefault("boto3", None)  # type: ignore[arg-type]
    sys.modules.setdefault("cffi", None)  # type: ignore[arg-type]
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy loads OpenBLAS
    if not any(_names_scheduler(arg) for arg in sys.argv[1:]):
        sys.modules.setdefault("distributed", None)  # type: ignore[arg-type]
    code = main()
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and not t.daemon]
    if others or sys.flags.dev_mode or "COVERAGE_PROCESS_START" in os.environ:
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more to say
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    console_main()
