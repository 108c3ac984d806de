"""Progress and the run log: one line per step with its time, and ``hazardmap.log``.

Steps report on the ``hazardmap.progress`` logger (INFO): ``read inputs (0.8 s)``. The CLI
prints them when stderr is not a terminal (cron, CI logs; on a terminal tqdm draws bars),
and every run collects its messages (INFO and above of the ``hazardmap`` loggers, plus the
versions of hazardmap and its libraries) into ``hazardmap.log`` in the output directory.
"""

from __future__ import annotations

import logging
import platform
import time
from collections.abc import Iterator
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version

log = logging.getLogger("hazardmap.progress")

#: Libraries whose versions head ``hazardmap.log``.
LIBRARIES = ("hazardmap", "numpy", "xarray", "dask", "rasterio", "netCDF4", "h5py", "scipy")

#: Lines kept in a run log (a bound: a run never holds more than this in memory).
MAX_LOG_LINES = 10_000


@contextmanager
def step(what: str) -> Iterator[None]:
    """Log ``what`` with the seconds it took once the block ends (also on error)."""
    start = time.perf_counter()
    try:
        yield
    finally:
        log_progress(what, time.perf_counter() - start)


def log_progress(what: str, seconds: float) -> None:
    """Log a step that ended ``seconds`` after it began, as :func:`step` does."""
    log.info("%s (%.1f s)", what, seconds)


def _version(name: str) -> str:
    try:
        return version(name)
    except PackageNotFoundError:
        return "not installed"


def versions() -> str:
    """One line: Python and the versions of :data:`LIBRARIES` (GDAL's through rasterio)."""
    parts = [f"python {platform.python_version()}"]
    parts += [f"{name} {_version(name)}" for name in LIBRARIES]
    try:
        from rasterio import __gdal_version__

        parts.append(f"GDAL {__gdal_version__}")
    except ImportError:  # pragma: no cover - rasterio is a dependency
        pass
    return ", ".join(parts)


class RunLog(logging.Handler):
    """Collects a run's log records (bounded) for ``hazardmap.log``."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.lines: list[str] = []
        self.dropped = 0
        self.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        if len(self.lines) < MAX_LOG_LINES:
            self.lines.append(self.format(record))
        else:
            self.dropped += 1

    def text(self) -> str:
        """The log so far, headed by the versions."""
        tail = [f"... {self.dropped} more lines not kept"] if self.dropped else []
        return "\n".join([f"versions: {versions()}", *self.lines, *tail]) + "\n"


@contextmanager
def collect_run_log() -> Iterator[RunLog]:
    """Attach a :class:`RunLog` to the ``hazardmap`` loggers for the block."""
    handler = RunLog()
    root = logging.getLogger("hazardmap")
    root.addHandler(handler)
    try:
        yield handler
    finally:
        root.removeHandler(handler)
