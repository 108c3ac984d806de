"""``hazardmap validate`` on a depth time series (issue 17): the number of time steps the
selection picks and their first and last time, not "1 scenarios"; a mix refused as by run."""

from __future__ import annotations

from pathlib import Path

import pytest

from hazardmap.cli import main

ROOT = Path(__file__).resolve().parents[2]
SEASON = ROOT / "workflows" / "season.toml"
DEM = ROOT / "data" / "tirol_wog_5m.tif"
SERIES = ROOT / "data" / "tirol_wog_hs_series.nc"


def _workflow(tmp_path: Path, scenarios: str) -> Path:
    wf = tmp_path / "wf.toml"
    wf.write_text(f'[dem]\npath = "{DEM}"\n{scenarios}[output]\nformats = ["netcdf"]\n')
    return wf


def _series(name: str, extra: str = "") -> str:
    return f'[[scenario]]\nname = "{name}"\ndepth_raster = "{SERIES}"\nvariable = "hs"\n{extra}'


def test_validate__season_says_its_time_steps(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(SEASON)]) == 0
    out = capsys.readouterr().out
    assert "OK (10 time steps, 2026-01-10 to 2026-01-19, DEM 490 x 555 cells" in out
    assert "1 scenarios" not in out


def test_validate__a_time_range_thinned(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    extra = 'time = ["2026-01-11", "2026-01-16"]\nevery = "2D"\n'
    assert main(["validate", str(_workflow(tmp_path, _series("season", extra)))]) == 0
    assert "OK (3 time steps, 2026-01-11 to 2026-01-15," in capsys.readouterr().out


def test_validate__two_series_each_described(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    two = _series("a", 'time = "2026-01-12"\n') + _series(
        "b", 'time = ["2026-01-18", "2026-01-19"]\n'
    )
    assert main(["validate", str(_workflow(tmp_path, two))]) == 0
    out = capsys.readouterr().out
    assert "2 time series (a: 1 time step, 2026-01-12; b: 2 time steps, 2026-01-18 to" in out


def test_validate__series_mixed_with_a_depth_scenario_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mixed = _series("season") + '[[scenario]]\nname = "hs40"\ndepth_m = 0.4\n'
    assert main(["validate", str(_workflow(tmp_path, mixed))]) != 0
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "hs40 are not time series" in captured.err and "two workflows" in captured.err
