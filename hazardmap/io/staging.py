"""Atomic output directories.

A run writes every file into a hidden staging directory beside the target,
``.<name>.partial-<host>-<pid>-<random>``, and renames it to the target only when all
outputs are complete (each file fsync-ed first, so a crash after the rename cannot leave
empty files behind). Guarantees:

- on any error, Ctrl-C (``KeyboardInterrupt``) or ``SystemExit`` the staging directory is
  removed, and an earlier result at the target is never touched;
- an existing target is refused without ``overwrite``; with it, only a directory that is a
  previous hazardmap output (it holds :data:`MARKER`, or a legacy ``summary.json`` naming
  ``hazardmap_version``) or an empty directory is replaced, never e.g. ``--out .`` or ``~``;
- an unwritable output location is refused by :func:`check_target` before any work;
- write errors become :class:`~hazardmap.exceptions.OutputError` (exit 4): ``disk full``
  when the error is ENOSPC/EDQUOT or the output file system has under
  :data:`LOW_SPACE_BYTES` free (netCDF4 reports a full disk as a bare ``RuntimeError``);
- a run killed hard (SIGKILL, power loss) leaves its staging directory; the next run to the
  same target on the same host removes staging directories whose process is gone, and if
  the kill fell between the two renames of a replacement it puts the previous result back.
"""

from __future__ import annotations

import ctypes
import errno
import logging
import os
import platform
import re
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hazardmap.exceptions import HazardmapError, OutputError

log = logging.getLogger(__name__)

#: File put into every finished output directory; ``overwrite`` replaces only such dirs.
MARKER = ".hazardmap-output"
MARKER_TEXT = "This directory is a hazardmap output; `hazardmap run --overwrite` replaces it.\n"

#: Below this many free bytes on the output file system, a failed write means "disk full".
LOW_SPACE_BYTES = 64 * 2**20

_DISK_FULL = {errno.ENOSPC, errno.EDQUOT}
_NOT_WRITABLE = {errno.EACCES, errno.EPERM, errno.EROFS}


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9]", "", platform.node())[:32] or "host"


def _prefix(target: Path, kind: str) -> str:
    return f".{target.name}.{kind}-{_host()}-{os.getpid()}-"


def _is_replaceable(target: Path) -> bool:
    """True for an empty directory or a previous hazardmap output."""
    if (target / MARKER).is_file() or not any(target.iterdir()):
        return True
    summary = target / "summary.json"
    try:
        return summary.is_file() and '"hazardmap_version"' in summary.read_text("utf-8")
    except (OSError, UnicodeDecodeError):
        return False


def _existing_ancestor(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _check_writable(target: Path) -> None:
    """Refuse a target whose nearest existing ancestor is a file or is not writable."""
    base = _existing_ancestor(target.parent)
    if not base.is_dir():
        raise OutputError(
            f"cannot create the output directory {target}: {base} is a file, not a directory; "
            "choose another --out"
        )
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".hazardmap-probe-", dir=base))
    except OSError as exc:
        raise OutputError(
            f"cannot create the output directory {target}: {base} is not writable "
            f"({exc.strerror}); choose a writable --out"
        ) from exc


def check_target(target: Path, overwrite: bool) -> None:
    """Refuse an existing target (without ``overwrite``), a non-directory, a directory that
    is not a hazardmap output, or an output location that cannot be written.

    First cleans up after killed runs to the same target (:func:`remove_stale_stages`), so
    a previous result restored from an interrupted replacement counts as existing.

    Raises:
        OutputError: as above.
    """
    target = Path(target).absolute()
    if target.is_symlink() and not target.exists():
        raise OutputError(
            f"output {target} is a symbolic link to a missing directory; remove the link or "
            "choose another --out"
        )
    if target.parent.is_dir():
        remove_stale_stages(target)
    if target.exists() and not overwrite:
        raise OutputError(
            f"output directory {target} exists already; pass --overwrite (or set "
            "[output] overwrite = true) to replace it, or choose another --out"
        )
    if target.exists() and not target.is_dir():
        raise OutputError(f"output {target} exists and is not a directory; remove it first")
    if target.exists() and not _is_replaceable(target):
        raise OutputError(
            f"output directory {target} exists and is not a hazardmap output (no {MARKER} "
            "file); refusing to replace it even with --overwrite: choose another --out, or "
            "empty or remove it yourself"
        )
    _check_writable(target)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: it exists, under another user
        return True
    return True


def remove_stale_stages(target: Path) -> None:
    """Clean up after runs to ``target`` on this host that were killed hard.

    Removes their ``.partial-`` staging directories; an ``.old-`` directory left between
    the two renames of a replacement is moved back to ``target`` if ``target`` is missing
    (the previous complete result), else removed. Directories of live processes, of other
    hosts, or without a pid in their name are left alone.
    """
    pattern = re.compile(
        rf"^\.{re.escape(target.name)}\.(partial|old)-{re.escape(_host())}-(\d+)-[A-Za-z0-9_]+$"
    )
    try:
        entries = sorted(target.parent.iterdir())
    except OSError:  # unreadable parent: _check_writable reports it
        return
    for path in entries:
        m = pattern.match(path.name)
        if m is None or not path.is_dir() or _alive(int(m.group(2))):
            continue
        previous = path / target.name
        if m.group(1) == "old" and previous.is_dir() and not target.exists():
            log.warning("restoring %s from an interrupted replacement (%s)", target, path)
            try:
                os.replace(previous, target)
            except OSError as exc:
                log.warning("cannot restore %s from %s (%s); left in place", target, path, exc)
                continue
        else:
            log.warning("removing %s left by a killed run (pid %s)", path, m.group(2))
        shutil.rmtree(path, ignore_errors=True)


def _low_space(path: Path) -> bool:
    try:
        return shutil.disk_usage(path).free < LOW_SPACE_BYTES
    except OSError:
        return False


def _output_error(exc: BaseException, stage: Path, target: Path) -> OutputError:
    """An :class:`OutputError` naming the output file (as it would be named in ``target``)."""
    filename = getattr(exc, "filename", None)
    where = str(target)
    if filename:
        file = Path(os.fsdecode(filename))
        where = str(target / file.relative_to(stage)) if file.is_relative_to(stage) else str(file)
    code = getattr(exc, "errno", None)
    detail = getattr(exc, "strerror", None) or str(exc)
    if code in _DISK_FULL or _low_space(stage):
        free = shutil.disk_usage(stage.parent).free / 2**20
        return OutputError(
            f"disk full while writing {where} ({detail}; {free:.0f} MiB free on the output "
            f"file system); free some space or choose another --out. Nothing was written to "
            f"{target}"
        )
    if code in _NOT_WRITABLE:
        return OutputError(
            f"cannot write {where} ({detail}); choose a writable --out. Nothing was written "
            f"to {target}"
        )
    return OutputError(f"cannot write {where} ({detail}). Nothing was written to {target}")


def _finish(stage: Path) -> None:
    """Mark the stage as a hazardmap output and flush every file to disk."""
    (stage / MARKER).write_text(MARKER_TEXT, encoding="utf-8")
    for path in sorted(stage.rglob("*"), reverse=True):
        fsync_path(path)
    fsync_path(stage)
    os.chmod(stage, 0o755)


def fsync_path(path: Path) -> None:
    """Flush one file (or directory) to disk. Writers may flush a big file as soon as it is
    complete, while the run goes on; the commit's flush then finds it written."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sync_file_range() -> Any:
    """Linux's ``sync_file_range`` from the C library, or None where there is none."""
    try:
        call = ctypes.CDLL(None, use_errno=True).sync_file_range
    except (AttributeError, OSError):
        return None
    call.argtypes = [ctypes.c_int, ctypes.c_longlong, ctypes.c_longlong, ctypes.c_uint]
    return call


_SYNC_FILE_RANGE = _sync_file_range() if sys.platform.startswith("linux") else None
_SYNC_FILE_RANGE_WRITE = 2  #: start writing the range's dirty pages, do not wait


def start_writeback(path: Path) -> None:
    """Start writing a file's dirty pages to disk now, without waiting for it (issue 13,
    session 10). The kernel otherwise writes back only past ~10 % of RAM dirty, so every
    byte of a run waited for the commit's flush: ~1.6 GB at 8192², 2-3 s of disk, stalling
    the end of the run. Linux only (``sync_file_range``); elsewhere nothing."""
    if _SYNC_FILE_RANGE is None:
        return
    fd = os.open(path, os.O_RDONLY)
    try:
        _SYNC_FILE_RANGE(fd, 0, 0, _SYNC_FILE_RANGE_WRITE)
    finally:
        os.close(fd)


@contextmanager
def staged_directory(target: Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a staging directory that becomes ``target`` when the block ends without error.

    Raises:
        OutputError: target refused (see :func:`check_target`), or a write failed (any
            ``OSError``, or any error while the disk is full) inside the block.
    """
    target = Path(target).absolute()
    check_target(target, overwrite)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=_prefix(target, "partial"), dir=target.parent))
    except OSError as exc:
        raise OutputError(
            f"cannot create the output directory in {target.parent} ({exc.strerror}); choose a "
            "writable --out"
        ) from exc
    try:
        try:
            yield stage
            _finish(stage)
        except HazardmapError:
            raise
        except OSError as exc:
            raise _output_error(exc, stage, target) from exc
        except Exception as exc:
            if _low_space(stage):
                raise _output_error(exc, stage, target) from exc
            raise
        _replace(stage, target, overwrite)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _replace(stage: Path, target: Path, overwrite: bool) -> None:
    old: Path | None = None
    try:
        if target.exists():
            check_target(target, overwrite)
            old = Path(tempfile.mkdtemp(prefix=_prefix(target, "old"), dir=target.parent))
            os.replace(target, old / target.name)
        os.replace(stage, target)
    except OSError as exc:
        if old is not None and (old / target.name).exists() and not target.exists():
            os.replace(old / target.name, target)
        raise OutputError(f"cannot move the finished outputs to {target} ({exc})") from exc
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    log.info("outputs written to %s", target)
