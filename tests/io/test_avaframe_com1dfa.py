"""The real client: AvaFrame's com1DFA runs our hand-off unmodified (issue 14).

com1DFA is compiled against numpy < 2, so it runs in its own environment: the Python named by
``HAZARDMAP_AVAFRAME_PYTHON`` (CI: a venv with ``pip install avaframe``), in a subprocess
driving a small script. The test is skipped when the variable is unset or the Python missing.
The driver reads the hand-off's own cfg override (``Inputs/CFGs/com1DFACfg.ini``, through
AvaFrame's ``cfgUtils.getModuleConfig``) and only shortens ``tEnd`` to keep the run short.
"""

from __future__ import annotations

import json
import os
import subprocess
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
import xarray as xr

from hazardmap.io import avaframe
from hazardmap.io.avaframe_options import AvaframeOptions
from hazardmap.mapping import map_hazard
from hazardmap.synthetic import synthetic_dem

PYTHON = os.environ.get("HAZARDMAP_AVAFRAME_PYTHON", "")
pytestmark = pytest.mark.skipif(
    not PYTHON or not Path(PYTHON).exists(),
    reason="HAZARDMAP_AVAFRAME_PYTHON (a Python with AvaFrame's com1DFA) is unset or missing",
)

#: Simulated time (s): enough for the release to start flowing.
T_END_S = 3

#: The driver run by AvaFrame's Python: com1DFA on an avalanche directory, with the hand-off's
#: own cfg override and the given GENERAL settings changed in memory only (argv: directory,
#: JSON settings); prints the settings AvaFrame used, its version and the run's seconds.
DRIVER = textwrap.dedent(
    """
    import json, sys, time
    from importlib.metadata import version
    from avaframe.in3Utils import cfgUtils
    from avaframe.com1DFA import com1DFA

    ava, settings = sys.argv[1], json.loads(sys.argv[2])
    cfg_main = cfgUtils.getGeneralConfig()
    cfg_main["MAIN"]["avalancheDir"] = ava
    cfg_main["MAIN"]["nCPU"] = "1"
    cfg_main["FLAGS"]["showPlot"] = "False"
    cfg_main["FLAGS"]["savePlot"] = "False"
    cfg = cfgUtils.getModuleConfig(com1DFA, ava, toPrint=False)  # reads Inputs/CFGs
    for key, value in settings.items():
        cfg["GENERAL"][key] = str(value)
    start = time.perf_counter()
    com1DFA.com1DFAMain(cfg_main, cfgInfo=cfg)
    info = {k: cfg["GENERAL"][k] for k in ("rho", "meshCellSize", "relThFromFile")}
    info.update(avaframe=version("avaframe"), seconds=time.perf_counter() - start)
    print("HAZARDMAP" + json.dumps(info))
    """
)


def _hand_off(cell_m: float) -> xr.Dataset:
    """A small valley (16 × 24 cells): a 35° slope above a flat floor, 0.6 m of snow."""
    dem = synthetic_dem("valley", shape=(16, 24), slope_deg=35.0, cell_size_m=cell_m)
    return map_hazard(dem, {"hs60": 0.60, "hs0": 0.0})


def run_com1dfa(
    ava: Path, tmp_path: Path, settings: dict[str, Any], timeout_s: float = 300
) -> dict[str, Any]:
    """Run com1DFA (AvaFrame's Python) on ``ava`` with ``settings``; what it used."""
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER, encoding="utf-8")
    proc = subprocess.run(
        [PYTHON, str(driver), str(ava), json.dumps(settings)],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        cwd=tmp_path,
        check=False,
    )
    tail = (proc.stdout + proc.stderr)[-3000:]
    assert proc.returncode == 0, f"com1DFA failed:\n{tail}"
    line = next(x for x in proc.stdout.splitlines() if x.startswith("HAZARDMAP"))
    info: dict[str, Any] = json.loads(line.removeprefix("HAZARDMAP"))
    return info


def _peak(ava: Path, kind: str) -> tuple[np.ndarray, rasterio.Affine]:
    files = sorted((ava / "Outputs" / "com1DFA" / "peakFiles").glob(f"*_{kind}.*"))
    rasters = [f for f in files if f.suffix in (".asc", ".tif")]
    assert rasters, f"no {kind} peak file in {ava}"
    with rasterio.open(rasters[0]) as src:
        return src.read(1, masked=True).filled(np.nan), src.transform


@pytest.mark.parametrize(
    ("cell_m", "release"),
    [(5.0, "shapefile"), (4.9977, "raster")],
    ids=["shapefile-5m", "raster-resampled-from-4.9977m"],
)
def test_com1dfa_runs_the_hand_off(cell_m: float, release: str, tmp_path: Path) -> None:
    ds = _hand_off(cell_m)
    opts = AvaframeOptions(release="raster" if release == "raster" else "shapefile")
    status = avaframe.write_avaframe_all(ds, tmp_path / "avaframe", opts)
    assert status["hs0"].startswith("skipped")  # no empty release file for AvaFrame
    ava = tmp_path / "avaframe" / "hs60"
    info = run_com1dfa(ava, tmp_path, {"tEnd": T_END_S})
    assert info["avaframe"].startswith("2.") and info["rho"] == "300"
    assert float(info["meshCellSize"]) == 5.0
    with rasterio.open(ava / "Inputs" / "dem.asc") as src:
        dem = src.read(1, masked=True).filled(np.nan)
        dem_transform = src.transform
    pft, transform = _peak(ava, "pft")
    # no remeshing: the peak field is on the DEM grid we wrote
    assert pft.shape == dem.shape and transform.almost_equals(dem_transform)
    flowing = np.nan_to_num(pft) > 0
    assert flowing.sum() >= 10 and float(np.nanmax(pft)) > 0.05
    assert np.isfinite(dem[flowing]).all()  # positive flow thickness inside the DEM
    pfv, _ = _peak(ava, "pfv")
    assert float(np.nanmax(pfv)) > 0  # and it moves
