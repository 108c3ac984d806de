"""A run's PNG pictures (quicklooks, stress-ratio maps, comparison plots), drawn from their
inputs alone, here or in a worker process (issue 13).

matplotlib holds the GIL while it draws: in the run's own process the pictures (~3.5 s for
the demo) took turns with the GeoTIFF, NetCDF and zone writers, and two cores ran at ~1.3.
:class:`PictureWorker` is a child Python (``python -P -m hazardmap.io.pictures``) started
before the mapping: it imports matplotlib while the scenarios are mapped, then reads pickled
parts from its stdin — a :class:`MapBase`, a :class:`ScenarioMaps` per scenario, a
:class:`Comparison` — and draws each as it comes (maps decimated to at most 2048 cells a
side; one scenario's ratio at a time, as when drawn in the run's process). The child runs
this same ``hazardmap`` (its directory first on ``PYTHONPATH``; ``-P``: not the working
directory), ignores Ctrl-C (the run stops it) and writes only into the run's staging
directory, which the run removes on failure after stopping it.
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from hazardmap.exceptions import OutputError
from hazardmap.io.map_info import MapInfo

if TYPE_CHECKING:
    from hazardmap.io.map_sheet import MapSheet

Extent = tuple[float, float, float, float]

#: Characters of the worker's error output quoted in the message of a failed drawing.
ERROR_TAIL_CHARS = 2000

#: The start of the worker's last stdout line, before its drawing time (s): found among
#: whatever else a library may print there.
SECONDS_LINE = "hazardmap-pictures-seconds"


@dataclass(frozen=True)
class MapBase:
    """What every map of a run shares (the first part of a run's pictures)."""

    stage: Path  #: the run's staging directory (``<scenario>/…png``, ``comparison_*.png``)
    shade: npt.NDArray[np.floating]  #: hillshade in [0, 1] of the (decimated) map grid
    extent: Extent  #: (left, right, bottom, top) in CRS units
    width_m: float  #: map width in metres (scale bar)
    geographic: bool  #: the grid is in degrees


@dataclass(frozen=True)
class ScenarioMaps:
    """One scenario's maps (a part per scenario: a run never holds every scenario's ratio)."""

    name: str
    classes: npt.NDArray[np.uint8]  #: hazard classes on the map grid (255 nodata)
    ratio: npt.NDArray[np.floating] | None  #: τ/τ* on the map grid (None: no ratio map)
    info: MapInfo  #: subtitle, footer and metadata


@dataclass(frozen=True)
class Comparison:
    """The last part: what the comparison plots need besides the scenarios' classes."""

    stats: dict[str, dict[str, Any]] = field(default_factory=dict)  #: summary per scenario
    depths_m: list[float] | None = None  #: mean depth per scenario
    times: npt.NDArray[np.datetime64] | None = None  #: a time series' steps (issue 17)


#: A part of a run's pictures: a :class:`MapBase` first, a :class:`ScenarioMaps` per
#: scenario, a :class:`Comparison` last.
Part = MapBase | ScenarioMaps | Comparison


class _Drawer:
    """Draws the parts as they come; keeps only the classes (for the small multiples)."""

    def __init__(self) -> None:
        self.base: MapBase | None = None
        self.classes: dict[str, npt.NDArray[np.uint8]] = {}
        self.footer = ""
        self.sheets: dict[bool, MapSheet] = {}  # the last page of each kind (ratio or not)

    def add(self, part: Part) -> None:
        if isinstance(part, MapBase):
            self.base, self.sheets = part, {}
            return
        b = self.base
        if b is None:
            raise ValueError("the pictures' MapBase must come first")
        if isinstance(part, ScenarioMaps):
            (b.stage / part.name).mkdir(exist_ok=True)
            title, path = f"{part.name}: hazard classes", b.stage / part.name / "quicklook.png"
            self._sheet(b, part.info, ratio=False).draw(part.classes, title, part.info, path)
            if part.ratio is not None:
                title = f"{part.name}: stress ratio τ/τ*"
                path = b.stage / part.name / "stress_ratio.png"
                self._sheet(b, part.info, ratio=True).draw(part.ratio, title, part.info, path)
            if not self.classes:  # the comparison maps' footer: the first scenario's
                self.footer = part.info.footer()
            self.classes[part.name] = part.classes
        else:
            self._comparisons(b, part)

    def _sheet(self, b: MapBase, info: MapInfo, ratio: bool) -> MapSheet:
        """Session 14: the page of the last scenario of this kind if the layout is the
        same (:func:`~hazardmap.io.map_sheet.sheet_key`), else a new one (its fixed parts
        rendered once: the same pixels as each map drawn whole, ~40 % less drawing)."""
        from hazardmap.io.map_sheet import MapSheet, sheet_key

        sheet = self.sheets.get(ratio)
        if sheet is None or sheet.key != sheet_key(b.extent, b.width_m, info):
            sheet = self.sheets[ratio] = MapSheet(b.shade, b.extent, b.width_m, info, ratio)
        return sheet

    def _comparisons(self, b: MapBase, c: Comparison) -> None:
        from hazardmap.io.comparison_plots import area_plot, small_multiples

        names = list(self.classes)
        if len(names) >= 2:
            area_plot(c.stats, c.depths_m, b.stage / "comparison_areas.png")
            small_multiples(
                b.shade,
                self.classes,
                b.extent,
                b.stage / "comparison_maps.png",
                width_m=b.width_m,
                geographic=b.geographic,
                footer=self.footer,
            )
        if c.times is not None and len(names) >= 2:
            from hazardmap.io.series_plots import series_area_plot

            series_area_plot(c.times, c.stats, names, b.stage / "series_areas.png")


def draw_pictures(parts: Iterable[Part]) -> None:
    """Draw and save the pictures of ``parts`` (imports matplotlib), one part at a time."""
    drawer = _Drawer()
    for part in parts:
        drawer.add(part)


class PictureWorker:
    """The child process that draws a run's pictures: :meth:`start` it early (it imports
    matplotlib meanwhile), :meth:`draw` once, :meth:`wait` for it; :meth:`stop` kills it
    if it is still running (always call it, e.g. in a ``finally``)."""

    def __init__(self, proc: subprocess.Popen[bytes], errors: IO[bytes]) -> None:
        self._proc, self._errors = proc, errors
        self._sender: threading.Thread | None = None
        self._failed: Exception | None = None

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

    def draw(self, parts: Iterable[Part]) -> None:
        """Hand the ``parts`` to the child one by one, from a thread (``parts`` is iterated
        there: a generator computes each part when the pipe takes it; the pipe takes them
        as fast as the child draws, and the run goes on meanwhile)."""
        self._sender = threading.Thread(
            target=self._send, args=(parts,), name="pictures", daemon=True
        )
        self._sender.start()

    def _send(self, parts: Iterable[Part]) -> None:
        assert self._proc.stdin is not None
        try:
            for part in parts:
                pickle.dump(part, self._proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self._proc.stdin.close()
        except (BrokenPipeError, ValueError):  # the child ended or was stopped: wait() says
            pass
        except Exception as exc:  # computing a part failed: the child is told, wait() says
            self._failed = exc
            self._proc.kill()

    def wait(self) -> float:
        """Wait for the child; the seconds it drew for. A failed drawing raises
        :class:`~hazardmap.exceptions.OutputError` with the child's error message."""
        assert self._proc.stdout is not None
        said = self._proc.stdout.read().decode("ascii", "replace").strip()
        rc = self._proc.wait()
        if self._sender is not None:
            self._sender.join()
        if self._failed is not None:
            raise self._failed
        if rc != 0:
            self._errors.seek(0)
            text = self._errors.read().decode("utf-8", "replace").strip()
            raise OutputError(
                f"drawing the PNG pictures failed (worker exit code {rc}): "
                f"{text[-ERROR_TAIL_CHARS:] or 'no message'}"
            )
        return _drawing_seconds(said)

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


def _drawing_seconds(said: str) -> float:
    """The drawing time the worker printed (:data:`SECONDS_LINE`) in its stdout ``said``;
    0.0 if it printed none (no part came) or an unreadable one (the time is only logged)."""
    for line in reversed(said.splitlines()):
        key, _, value = line.strip().partition(" ")
        if key == SECONDS_LINE:
            try:
                return float(value)
            except ValueError:
                return 0.0
    return 0.0


def _child() -> int:
    """The worker: imports, then parts from stdin, each drawn as it comes, until EOF.

    The imports run without the cyclic garbage collector, then are frozen (``gc.freeze``:
    later collections skip them), as in the run's own process (issue 13, session 13:
    matplotlib's ~70 000 objects made the collector ~0.5 s of the worker's 1.5 s of
    imports on a slow machine).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent run stops it
    gc.disable()
    import hazardmap.io.comparison_plots
    import hazardmap.io.map_sheet  # noqa: F401 (imported while the parent maps)

    gc.freeze()
    gc.enable()

    # run as ``__main__``: the classes unpickled are those of the imported module
    from hazardmap.io.pictures import Comparison, MapBase, ScenarioMaps, _Drawer

    drawer, start = _Drawer(), None
    while True:
        try:
            part = pickle.load(sys.stdin.buffer)
        except EOFError:  # all sent (or the parent stopped before sending)
            break
        if not isinstance(part, MapBase | ScenarioMaps | Comparison):
            print(f"expected a picture part on stdin, got {type(part).__name__}", file=sys.stderr)
            return 2
        start = start if start is not None else time.perf_counter()
        try:
            drawer.add(part)
        except Exception as exc:
            print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
            return 1
    if start is not None:
        print(f"{SECONDS_LINE} {time.perf_counter() - start:.3f}", flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover (run as the worker's child)
    sys.exit(_child())
