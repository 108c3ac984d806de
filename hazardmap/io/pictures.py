"""A run's PNG pictures (quicklooks, stress-ratio maps, comparison plots), drawn from their
inputs alone, here or in a worker process (issue 13).

matplotlib holds the GIL while it draws: in the run's own process the pictures (~3.5 s for
the demo) took turns with the GeoTIFF, NetCDF and zone writers, and two cores ran at ~1.3.
:class:`PictureWorker` is a child Python (``python -P -m hazardmap.io.pictures``) started
before the mapping: it imports matplotlib while the scenarios are mapped, then reads one
pickled :class:`Pictures` from its stdin, draws it and exits. Its inputs are small (maps
decimated to at most 2048 cells a side). The child runs this same ``hazardmap`` (its
directory first on ``PYTHONPATH``; ``-P``: not the working directory), ignores Ctrl-C (the
run stops it) and writes only into the run's staging directory, which the run removes on
failure after stopping it.
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.typing as npt

from hazardmap.exceptions import OutputError
from hazardmap.io.map_info import MapInfo

Extent = tuple[float, float, float, float]

#: Characters of the worker's error output quoted in the message of a failed drawing.
ERROR_TAIL_CHARS = 2000


@dataclass(frozen=True)
class Pictures:
    """Everything the pictures of a run are drawn from (picklable, no xarray)."""

    stage: Path  #: the run's staging directory (``<scenario>/…png``, ``comparison_*.png``)
    shade: npt.NDArray[np.floating]  #: hillshade in [0, 1] of the (decimated) map grid
    classes: dict[str, npt.NDArray[np.uint8]]  #: hazard classes per scenario, same grid
    ratios: dict[str, npt.NDArray[np.floating]]  #: τ/τ* per scenario (empty: none)
    infos: dict[str, MapInfo]  #: subtitle, footer and metadata per scenario
    extent: Extent  #: (left, right, bottom, top) in CRS units
    width_m: float  #: map width in metres (scale bar)
    geographic: bool  #: the grid is in degrees
    stats: dict[str, dict[str, Any]] = field(default_factory=dict)  #: summary per scenario
    depths_m: list[float] | None = None  #: mean depth per scenario (comparison plot)
    times: npt.NDArray[np.datetime64] | None = None  #: a time series' steps (issue 17)


def draw_pictures(p: Pictures) -> None:
    """Draw and save every picture of ``p`` (imports matplotlib)."""
    from hazardmap.io.comparison_plots import area_plot, small_multiples
    from hazardmap.io.quicklook import quicklook, stress_ratio_map

    names = list(p.classes)
    for scen in names:
        (p.stage / scen).mkdir(exist_ok=True)
        info = p.infos[scen]
        title = f"{scen}: hazard classes"
        path = p.stage / scen / "quicklook.png"
        quicklook(p.shade, p.classes[scen], p.extent, p.width_m, title, path, info=info)
        if scen in p.ratios:
            title, path = f"{scen}: stress ratio τ/τ*", p.stage / scen / "stress_ratio.png"
            stress_ratio_map(p.shade, p.ratios[scen], p.extent, p.width_m, title, path, info=info)
    if len(names) >= 2:
        area_plot(p.stats, p.depths_m, p.stage / "comparison_areas.png")
        small_multiples(
            p.shade,
            p.classes,
            p.extent,
            p.stage / "comparison_maps.png",
            width_m=p.width_m,
            geographic=p.geographic,
            footer=p.infos[names[0]].footer(),
        )
    if p.times is not None and len(names) >= 2:
        from hazardmap.io.series_plots import series_area_plot

        series_area_plot(p.times, p.stats, names, p.stage / "series_areas.png")


def usable_cores() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class PictureWorker:
    """The child process that draws a run's pictures: :meth:`start` it early (it imports
    matplotlib meanwhile), :meth:`draw` once, :meth:`wait` for it; :meth:`stop` kills it
    if it is still running (always call it, e.g. in a ``finally``)."""

    def __init__(self, proc: subprocess.Popen[bytes], errors: IO[bytes]) -> None:
        self._proc, self._errors, self._sent = proc, errors, 0.0
        self._sender: threading.Thread | None = None

    @classmethod
    def start(cls) -> PictureWorker:
        """Start the child: the same Python and the same ``hazardmap`` as this process."""
        package_parent = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (package_parent, env.get("PYTHONPATH")) if p)
        errors = tempfile.TemporaryFile()
        try:
            proc = subprocess.Popen(
                [sys.executable, "-P", "-m", "hazardmap.io.pictures"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=errors,
                env=env,
            )
        except BaseException:
            errors.close()
            raise
        return cls(proc, errors)

    def draw(self, pictures: Pictures) -> None:
        """Hand ``pictures`` to the child, from a thread: the pipe takes them as fast as the
        child reads, and it reads once its imports are done (the run goes on meanwhile)."""
        self._sent = time.perf_counter()
        self._sender = threading.Thread(
            target=self._send, args=(pictures,), name="pictures", daemon=True
        )
        self._sender.start()

    def _send(self, pictures: Pictures) -> None:
        assert self._proc.stdin is not None
        try:
            pickle.dump(pictures, self._proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self._proc.stdin.close()
        except (BrokenPipeError, ValueError):  # the child ended or was stopped: wait() says
            pass

    def wait(self) -> float:
        """Wait for the child; the seconds it drew for. A failed drawing raises
        :class:`~hazardmap.exceptions.OutputError` with the child's error message."""
        assert self._proc.stdout is not None
        said = self._proc.stdout.read().decode("ascii", "replace").strip()
        rc = self._proc.wait()
        if self._sender is not None:
            self._sender.join()
        try:
            seconds = float(said)
        except ValueError:
            seconds = time.perf_counter() - self._sent
        if rc != 0:
            self._errors.seek(0)
            text = self._errors.read().decode("utf-8", "replace").strip()
            raise OutputError(
                f"drawing the PNG pictures failed (worker exit code {rc}): "
                f"{text[-ERROR_TAIL_CHARS:] or 'no message'}"
            )
        return seconds

    def stop(self) -> None:
        """Kill the child if it still runs (no picture is written after this returns)."""
        if self._proc.poll() is None:
            self._proc.kill()
        self._proc.wait()
        if self._sender is not None:  # its pipe is broken now: it ends
            self._sender.join()
        for pipe in (self._proc.stdin, self._proc.stdout):
            if pipe is not None and not pipe.closed:
                try:
                    pipe.close()
                except BrokenPipeError:
                    pass
        self._errors.close()


def _child() -> int:
    """The worker: imports, then one :class:`Pictures` from stdin, drawn."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent run stops it
    import hazardmap.io.comparison_plots
    import hazardmap.io.quicklook  # noqa: F401 (imported while the parent maps)

    # run as ``__main__``: the classes unpickled are those of the imported module
    from hazardmap.io.pictures import Pictures, draw_pictures

    try:
        pictures = pickle.load(sys.stdin.buffer)
    except EOFError:  # the parent stopped before sending: nothing to draw
        return 0
    if not isinstance(pictures, Pictures):
        print(f"expected Pictures on stdin, got {type(pictures).__name__}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    try:
        draw_pictures(pictures)
    except Exception as exc:
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(f"{time.perf_counter() - start:.3f}")
    return 0


if __name__ == "__main__":  # pragma: no cover (run as the worker's child)
    sys.exit(_child())
