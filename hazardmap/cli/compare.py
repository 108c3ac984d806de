"""``hazardmap compare``: compare two scenarios of an existing ``hazard.nc``.

argparse and printing only; the work is :func:`hazardmap.results.compare_result`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hazardmap.cli.common import frozen_imports, say


def cmd_compare(args: argparse.Namespace) -> int:
    """Write the change layer and statistics of one pair; print where."""
    with frozen_imports():
        from hazardmap.results import compare_result

    out = compare_result(args.result, args.base, args.against, args.out, args.overwrite)
    say(args, f"comparison written to {out}")
    return 0


def add_parser(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], parent: argparse.ArgumentParser
) -> None:
    """Add the ``compare`` subcommand."""
    cmp = sub.add_parser(
        "compare",
        parents=[parent],
        help="compare two scenarios of an existing hazard.nc",
        epilog="example: hazardmap compare out/demo/hazard.nc --base hs25 --against hs60",
    )
    cmp.add_argument("result", type=Path, help="hazard.nc written by hazardmap run")
    cmp.add_argument("--base", required=True, help="base scenario A")
    cmp.add_argument("--against", required=True, help="scenario B compared with A")
    cmp.add_argument(
        "--out",
        type=Path,
        help="output directory (default: <run>_compare_<A>_vs_<B> beside the run folder, "
        "outside it, since `run --overwrite` replaces the run folder)",
    )
    cmp.add_argument("--overwrite", action="store_true")
    cmp.set_defaults(func=cmd_compare)
