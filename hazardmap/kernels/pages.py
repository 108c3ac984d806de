"""Which memory pages fresh arrays ask for, and faulting them in early (issue 13, sessions 7-8).

numpy asks Linux for transparent huge pages (``madvise(MADV_HUGEPAGE)``) for every array of
4 MiB or more. On a machine of its own a huge page is cheaper to fault in than 512 small
ones. In a virtual machine whose balloon device reports free memory to the host (Linux
*free page reporting*, the virtio balloon's ``VIRTIO_BALLOON_F_REPORTING``) it is not: the
guest hands every free block of ``page_reporting_order`` pages back to the host, so a fresh
huge page is fresh host memory too, and the host faults it in 4 KiB at a time. Measured on
such a VM (2 cores, reporting order 9 = one huge page): first-touch of a 2 GiB array took
2.5-6.4 s with huge pages and 1.0 s with small ones; ``map_hazard`` of one 8192² scenario
2.2-5.0 s against 1.75-2.25 s (``benchmarks/results/scale.md``, session 7).

:func:`small_pages` turns numpy's request off while hazardmap computes on such a machine,
and leaves it alone elsewhere, or where the user set ``NUMPY_MADVISE_HUGEPAGE`` (numpy's own
switch: the user's choice wins).

:func:`populate` (session 8) faults an array's pages in without
writing it (Linux's ``MADV_POPULATE_WRITE``), ~1.1 µs a 4 KiB page here against ~1.6 µs for
first-touch faults, and :func:`populate_all` does it on every core side by side:
``map_hazard`` faults its fresh layers in (terrain, each scenario's, the labels) before the
kernels write them.
"""

from __future__ import annotations

import ctypes
import functools
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any, ParamSpec, TypeVar

import numpy as np

from hazardmap.kernels.cores import usable_threads

#: Bit of ``VIRTIO_BALLOON_F_REPORTING`` in a virtio device's feature string.
BALLOON_REPORTING_BIT = 5
VIRTIO_ID_BALLOON = 0x0005
SYSFS = Path("/sys")

P = ParamSpec("P")
R = TypeVar("R")


def _read(path: Path) -> str | None:
    try:
        return path.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError):
        return None


def reports_free_pages(sysfs: Path = SYSFS) -> bool:
    """True where a virtio balloon reports free blocks as large as a huge page to the host.

    Reads Linux's sysfs only (``/sys/bus/virtio/devices/*/{device,features}``,
    ``/sys/module/page_reporting/parameters/page_reporting_order`` and
    ``/sys/kernel/mm/transparent_hugepage/hpage_pmd_size``); False wherever one is missing.
    """
    order = _read(sysfs / "module/page_reporting/parameters/page_reporting_order")
    huge = _read(sysfs / "kernel/mm/transparent_hugepage/hpage_pmd_size")
    if order is None or huge is None or not order.isdigit() or not huge.isdigit():
        return False
    if (4096 << int(order)) > int(huge):  # only blocks larger than a huge page are reported
        return False
    for device in sorted((sysfs / "bus/virtio/devices").glob("*")):
        features = _read(device / "features") or ""
        is_balloon = _read(device / "device") == f"0x{VIRTIO_ID_BALLOON:04x}"
        if is_balloon and features[BALLOON_REPORTING_BIT : BALLOON_REPORTING_BIT + 1] == "1":
            return True
    return False


@functools.cache
def prefer_small_pages() -> bool:
    """Whether hazardmap's fresh arrays should use small pages in this process."""
    return "NUMPY_MADVISE_HUGEPAGE" not in os.environ and reports_free_pages()


def _hugepage_switch() -> Callable[[bool], bool] | None:
    """numpy's setter of its huge-page request (returns the previous setting), if any."""
    core = getattr(np, "_core", None)
    multiarray = getattr(core, "multiarray", None)
    setter = getattr(multiarray, "_set_madvise_hugepage", None)
    return setter if callable(setter) else None


@contextmanager
def small_pages(enabled: bool | None = None) -> Iterator[None]:
    """Inside: numpy does not ask for huge pages, where :func:`prefer_small_pages` (or
    ``enabled``) says so. The previous setting is restored on leaving."""
    setter = _hugepage_switch()
    if setter is None or not (prefer_small_pages() if enabled is None else enabled):
        yield
        return
    previous = setter(False)
    try:
        yield
    finally:
        setter(previous)


def on_small_pages(func: Callable[P, R]) -> Callable[P, R]:
    """``func`` run inside :func:`small_pages` (hazardmap's entry points: map_hazard, a run)."""

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with small_pages():
            return func(*args, **kwargs)

    return wrapper


#: Linux's ``MADV_POPULATE_WRITE`` (5.14+): fault pages in as if written, without writing.
MADV_POPULATE_WRITE = 23
PAGE_BYTES = 4096


@functools.cache
def _madvise() -> Callable[[int, int, int], int] | None:
    """libc's ``madvise`` (None where there is none: not Linux, no libc)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.madvise
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    fn.restype = ctypes.c_int
    return fn


def populate(array: np.ndarray[Any, Any]) -> bool:
    """Fault in the whole pages of a C-contiguous array's memory (``MADV_POPULATE_WRITE``)
    without touching its values: safe while other threads write to it. False where the
    kernel cannot (older than Linux 5.14, not Linux, not contiguous): nothing is done."""
    madvise = _madvise()
    if madvise is None or not array.flags.c_contiguous or array.nbytes < PAGE_BYTES:
        return False
    addr = int(array.ctypes.data)
    start = -(-addr // PAGE_BYTES) * PAGE_BYTES
    end = (addr + array.nbytes) // PAGE_BYTES * PAGE_BYTES
    return end <= start or madvise(start, end - start, MADV_POPULATE_WRITE) == 0


def populate_all(arrays: Iterable[np.ndarray[Any, Any]], threads: int | None = None) -> None:
    """:func:`populate` fresh arrays before they are written, each cut into ``threads``
    (default: the usable cores) contiguous parts faulted in side by side (2 threads:
    ~0.17 s a GiB here, where the first writes of a compiled kernel fault it in at ~0.4 s a
    GiB a thread)."""
    threads = threads or usable_threads()
    parts = []
    for array in arrays:
        flat = array.reshape(-1) if array.flags.c_contiguous else None
        if flat is None or flat.size == 0:
            continue
        step = -(-flat.size // threads)
        parts += [flat[i : i + step] for i in range(0, flat.size, step)]
    if threads <= 1 or len(parts) <= 1:
        for part in parts:
            populate(part)
        return
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(populate, parts))
