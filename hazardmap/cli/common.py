"""Helpers shared by the commands: the options accepted before and after the subcommand,
and the numerical stack's import."""

from __future__ import annotations

import argparse
import gc
from collections.abc import Iterator
from contextlib import contextmanager


def global_options(default: object) -> argparse.ArgumentParser:
    """A parent parser with ``-v``, ``-q``, ``--debug``.

    The top-level parser uses real defaults; every subcommand uses ``argparse.SUPPRESS`` so
    that an option given before the subcommand is not reset by the subcommand's default.
    """
    parent = argparse.ArgumentParser(add_help=False)
    group = parent.add_argument_group("messages")
    group.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0 if default is None else default,
        help="more messages (-vv: debug)",
    )
    group.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=False if default is None else default,
        help="print errors only",
    )
    group.add_argument(
        "--debug",
        action="store_true",
        default=False if default is None else default,
        help="show tracebacks on errors",
    )
    return parent


def say(args: argparse.Namespace, text: str) -> None:
    """Print a result line unless ``-q`` was given."""
    if not args.quiet:
        print(text)


@contextmanager
def frozen_imports() -> Iterator[None]:
    """Import the numerical stack inside this block without the cyclic garbage collector,
    then freeze everything imported (``gc.freeze``: later collections skip it).

    Issue 13, session 12: the collector ran ~0.15 s of the ~1 s the run command's imports
    take, and every full collection after them walked their ~300 000 objects (~50 ms
    each); the cycles the imports leave behind hold ~2 MB. For the commands only, never
    for ``import hazardmap`` in someone else's program.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        if enabled:
            gc.enable()
