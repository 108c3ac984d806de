"""Pipeline: Python API, synthetic workflows, atomic outputs, CLI exit codes."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from hazardmap.cli import main
from hazardmap.exceptions import OutputError
from hazardmap.pipeline import map_hazard, run_workflow
from hazardmap.workflow import load_workflow
from tests.conftest import REPO


def test_map_hazard__api_returns_dataset_with_all_layers(
    make_dem: Callable[..., xr.DataArray],
) -> None:
    dem = make_dem("plane", shape=(30, 30), slope_deg=35.0)
    ds = map_hazard(dem, {"thin": 0.2, "thick": 0.6})
    assert list(ds["scenario"].values) == ["thin", "thick"]
    for name in (
        "elevation",
        "slope",
        "aspect",
        "snow_depth",
        "slab_thickness",
        "shear_stress",
        "stress_ratio",
        "triggerable",
        "remote_trigger",
        "hazard_class",
    ):
        assert name in ds
    tau = ds["shear_stress"].sel(scenario="thick").values[5, 5]
    assert abs(tau - 300 * 9.81 * 0.6 * np.sin(np.radians(35)) * np.cos(np.radians(35))) < 0.5
    assert (ds["hazard_class"].sel(scenario="thin") == 1).all()
    assert ds.rio.crs is not None


def test_run__synthetic_workflow_and_existing_output_refused(
    write_workflow: Callable[..., Path],
) -> None:
    wf_path = write_workflow("""
[dem]
synthetic = "ridge"
size = [40, 60]
[[scenario]]
name = "hs50"
depth_m = 0.5
[output]
dir = "res"
formats = ["netcdf"]
""")
    wf = load_workflow(wf_path)
    res = run_workflow(wf)
    assert (res.out_dir / "hazard.nc").exists() and not (
        res.out_dir / "hs50" / "quicklook.png"
    ).exists()
    mtime = (res.out_dir / "hazard.nc").stat().st_mtime_ns
    with pytest.raises(OutputError, match="exists already; pass --overwrite"):
        run_workflow(wf)
    assert (res.out_dir / "hazard.nc").stat().st_mtime_ns == mtime
    run_workflow(wf, overwrite=True)


def test_run__failure_leaves_no_partial_output(
    write_workflow: Callable[..., Path], tmp_path: Path
) -> None:
    wf_path = write_workflow(f"""
[dem]
synthetic = "plane"
size = 20
[[scenario]]
name = "ok"
depth_m = 0.5
[[scenario]]
name = "bad"
depth_raster = "{tmp_path / "missing.tif"}"
[output]
dir = "res"
""")
    assert main(["run", str(wf_path)]) == 3
    assert not any(p.name.startswith((".res", "res")) for p in tmp_path.iterdir())


def test_cli__exit_codes(
    write_workflow: Callable[..., Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = write_workflow("""
[dem]
synthetic = "valley"
size = [30, 45]
[[scenario]]
name = "a"
depth_m = 0.5
[output]
dir = "res"
formats = ["geotiff"]
""")
    assert main(["run", str(good)]) == 0
    assert "outputs in" in capsys.readouterr().out
    assert main(["run", str(good)]) == 4
    assert "exists already" in capsys.readouterr().err
    assert main(["validate", str(good)]) == 0
    bad = write_workflow("[dem]\nsynthetic = 'valley'\nbogus = 1\n", "bad.toml")
    assert main(["run", str(bad)]) == 2
    assert "unknown key 'bogus'" in capsys.readouterr().err
    assert main(["synth", "cone", str(tmp_path / "cone.tif"), "--size", "20"]) == 0
    assert main(["synth", "cone", str(tmp_path / "cone.tif")]) == 4


def test_cli__console_script_runs_bundled_demo(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "hazardmap.cli",
            "run",
            str(REPO / "workflows" / "demo.toml"),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert (out / "hazard.nc").exists() and (out / "summary.json").exists()
