"""Issue 13: the picture worker process (``hazardmap.io.pictures``)."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import xarray as xr
from PIL import Image

from hazardmap import outputs
from hazardmap.exceptions import OutputError
from hazardmap.io.map_parts import picture_parts
from hazardmap.io.pictures import (
    Comparison,
    MapBase,
    Part,
    PictureWorker,
    ScenarioMaps,
    draw_pictures,
)
from hazardmap.kernels.cores import usable_threads
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    dem = synthetic_dem("valley", shape=(30, 40), slope_deg=35.0)
    return map_hazard(dem, {"hs40": 0.40, "hs60": 0.60})


def _pictures(ds: xr.Dataset, stage: Path) -> list[Part]:
    return list(picture_parts(ds, stage, outputs.summarise(ds, None, 1.0)["scenarios"]))


def test_picture_parts__base_then_each_scenario_then_the_comparison(
    ds: xr.Dataset, tmp_path: Path
) -> None:
    parts = _pictures(ds, tmp_path)
    assert isinstance(parts[0], MapBase) and isinstance(parts[-1], Comparison)
    scenarios = parts[1:-1]
    assert [p.name for p in scenarios if isinstance(p, ScenarioMaps)] == ["hs40", "hs60"]
    for p in scenarios:
        assert isinstance(p, ScenarioMaps) and p.ratio is not None
        assert p.classes.shape == p.ratio.shape == parts[0].shade.shape


def test_worker_draws_what_draw_pictures_draws(ds: xr.Dataset, tmp_path: Path) -> None:
    (tmp_path / "here").mkdir(), (tmp_path / "there").mkdir()
    draw_pictures(_pictures(ds, tmp_path / "here"))
    worker = PictureWorker.start()
    try:
        worker.draw(_pictures(ds, tmp_path / "there"))
        assert worker.wait() > 0.0
    finally:
        worker.stop()
    here = sorted(p.relative_to(tmp_path / "here") for p in (tmp_path / "here").rglob("*.png"))
    there = sorted(p.relative_to(tmp_path / "there") for p in (tmp_path / "there").rglob("*.png"))
    assert here == there and len(here) == 2 * 2 + 2
    for rel in here:
        assert (tmp_path / "here" / rel).read_bytes() == (tmp_path / "there" / rel).read_bytes()
        with Image.open(tmp_path / "there" / rel) as im:
            assert im.format == "PNG" and im.size[0] > 100


def test_a_failed_drawing_is_an_output_error_with_the_workers_message(
    ds: xr.Dataset, tmp_path: Path
) -> None:
    pictures = _pictures(ds, tmp_path / "missing" / "dir")
    worker = PictureWorker.start()
    try:
        worker.draw(pictures)
        with pytest.raises(OutputError, match=r"PNG pictures failed.*FileNotFoundError"):
            worker.wait()
    finally:
        worker.stop()
    assert not (tmp_path / "missing").exists()


def test_a_part_that_cannot_be_computed_raises_its_error_and_stops_the_worker(
    ds: xr.Dataset, tmp_path: Path
) -> None:
    def parts() -> Iterator[Part]:
        yield from _pictures(ds, tmp_path)[:2]
        raise MemoryError("no memory for the next scenario's map")

    worker = PictureWorker.start()
    try:
        worker.draw(parts())
        with pytest.raises(MemoryError, match="next scenario"):
            worker.wait()
    finally:
        worker.stop()
    assert worker._proc.returncode is not None


def test_stop_before_or_while_drawing_leaves_no_process(ds: xr.Dataset, tmp_path: Path) -> None:
    idle = PictureWorker.start()
    idle.stop()  # never sent anything: it ends (EOF or killed)
    assert idle._proc.returncode is not None
    busy = PictureWorker.start()
    busy.draw(_pictures(ds, tmp_path))
    busy.stop()  # killed if still drawing: nothing runs after stop() returns
    assert busy._proc.returncode is not None
    files = {p: p.stat().st_size for p in tmp_path.rglob("*.png")}
    time.sleep(0.5)
    assert {p: p.stat().st_size for p in tmp_path.rglob("*.png")} == files


def test_a_run_that_fails_while_mapping_stops_its_worker(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hazardmap import pipeline
    from hazardmap.exceptions import InputDataError
    from hazardmap.workflow import load_workflow

    started: list[PictureWorker] = []
    start = PictureWorker.start

    def record() -> PictureWorker:
        started.append(start())
        return started[-1]

    def fail(*args: object) -> None:
        raise InputDataError("mapping failed on purpose")

    monkeypatch.setattr(PictureWorker, "start", staticmethod(record))
    monkeypatch.setattr(pipeline, "map_workflow", fail)
    dem = tmp_path / "dem.tif"
    synthetic_dem("valley", shape=(30, 40), slope_deg=35.0).rio.to_raster(dem)
    wf_path, out = tmp_path / "wf.toml", (tmp_path / "out").as_posix()
    wf_path.write_text(
        f'[dem]\npath = "{dem.as_posix()}"\n\n[[scenario]]\nname = "hs40"\ndepth_m = 0.4\n\n'
        f'[output]\ndir = "{out}"\nformats = ["png"]\n'
    )
    with pytest.raises(InputDataError, match="on purpose"):
        pipeline.run_workflow(load_workflow(wf_path))
    if usable_threads() >= 2:
        assert len(started) == 1 and started[0]._proc.returncode is not None
    assert not (tmp_path / "out").exists()


def test_the_worker_imports_this_hazardmap_not_the_working_directorys(
    ds: xr.Dataset, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A ``hazardmap`` package in the working directory (a shared folder, say) is not what
    the worker runs (``python -P``; this package's directory first on its path)."""
    trap = tmp_path / "cwd" / "hazardmap"
    trap.mkdir(parents=True)
    (trap / "__init__.py").write_text("raise SystemExit('the working directory was imported')\n")
    monkeypatch.chdir(tmp_path / "cwd")
    (tmp_path / "out").mkdir()
    worker = PictureWorker.start()
    try:
        worker.draw(_pictures(ds, tmp_path / "out"))
        worker.wait()
    finally:
        worker.stop()
    assert (tmp_path / "out" / "hs40" / "quicklook.png").is_file()


def test_the_drawing_time_is_found_among_other_output() -> None:
    """A library printing to the worker's stdout does not hide its drawing time."""
    from hazardmap.io.pictures import SECONDS_LINE, _drawing_seconds

    assert _drawing_seconds(f"{SECONDS_LINE} 1.250") == 1.25
    noisy = f"Fontconfig warning: ignoring C.UTF-8\n{SECONDS_LINE} 0.750\nbye\n"
    assert _drawing_seconds(noisy) == 0.75
    assert _drawing_seconds("") == 0.0  # no part came
    assert _drawing_seconds(f"{SECONDS_LINE} soon") == 0.0  # unreadable: only logged
    assert _drawing_seconds("3.5") == 0.0  # a bare number is someone else's
