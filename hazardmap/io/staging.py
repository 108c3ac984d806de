"""Atomic output directories.

A run writes every file into a hidden staging directory beside the target
(``.<name>.partial-<random>``) and renames it to the target only when all outputs are
complete. On any error or Ctrl-C the staging directory is removed, so a failed run leaves
no partial output and never touches an earlier result. An existing target is replaced only
with ``overwrite=True``.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hazardmap.exceptions import OutputError

log = logging.getLogger(__name__)


def check_target(target: Path, overwrite: bool) -> None:
    """Refuse an existing target without ``overwrite``, or a target that is a file."""
    if target.exists() and not overwrite:
        raise OutputError(
            f"output directory {target} exists already; pass --overwrite (or set "
            "[output] overwrite = true) to replace it, or choose another --out"
        )
    if target.exists() and not target.is_dir():
        raise OutputError(f"output {target} exists and is not a directory; remove it first")


@contextmanager
def staged_directory(target: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a staging directory that becomes ``target`` when the block ends without error."""
    target = Path(target).absolute()
    check_target(target, overwrite)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    except OSError as exc:
        raise OutputError(
            f"cannot create the output directory in {target.parent} ({exc.strerror}); choose a "
            "writable --out"
        ) from exc
    try:
        yield stage
        os.chmod(stage, 0o755)
        _replace(stage, target, overwrite)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _replace(stage: Path, target: Path, overwrite: bool) -> None:
    old: Path | None = None
    try:
        if target.exists():
            check_target(target, overwrite)
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
            os.replace(target, old / target.name)
        os.replace(stage, target)
    except OSError as exc:
        raise OutputError(f"cannot move the finished outputs to {target} ({exc})") from exc
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    log.info("outputs written to %s", target)
