"""The demo's AvaFrame folder runs in AvaFrame 2.1's com1DFA, unmodified (issue 14).

``workflows/demo.toml`` on the bundled DEM, through :func:`hazardmap.pipeline.run_workflow`,
with only the ``avaframe`` format and one scenario: ``hs30_nw`` as the demo writes it (the
wind-loaded lee slopes: 157 release zones, 16 000 release cells at 5 m), and ``hs40`` (377
zones) written at ``[output.avaframe] mesh_cell_size_m = 20`` (7 000 release cells). Its
runout (``[runout]``) is switched off: it does not touch the hand-off and costs ~25 s.
com1DFA then runs on the folder as written (its own ``Inputs/CFGs/com1DFACfg.ini``: rho,
meshCellSize, relThFromFile) with AvaFrame run settings only: ``tEnd`` 2 s and a mass per
particle (``MPPDIR``) of about one release cell's mass: one particle per cell, the least
com1DFA places.

Why not hs40 at 5 m: com1DFA 2.1's particle initialisation grows with the square of the release
cells (``initializeParticles`` appends each cell's particles with ``np.append``): hs40's
101 000 release cells took 265 s there alone, ~8 min in all, at any ``tEnd``. A coarser
``meshCellSize`` in AvaFrame's settings does not help: AvaFrame remeshes the DEM, the nodata
border grows by up to a coarse cell, and the release vertices one 5 m cell inside it fail
AvaFrame's own check ("This shape file is at least partially outside of dem extent"). A
coarse hand-off is written with ``[output.avaframe] mesh_cell_size_m`` instead (then
AvaFrame does not remesh): the second case, hs40 in ~20 s.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pyogrio.raw
import pytest
import rasterio
import rasterio.features
import shapely
from test_avaframe_com1dfa import PYTHON, run_com1dfa

from hazardmap.pipeline import run_workflow
from hazardmap.workflow import load_workflow

pytestmark = pytest.mark.skipif(
    not PYTHON or not Path(PYTHON).exists(),
    reason="HAZARDMAP_AVAFRAME_PYTHON (a Python with AvaFrame's com1DFA) is unset or missing",
)

DEMO = Path(__file__).resolve().parents[2] / "workflows" / "demo.toml"
#: AvaFrame run settings (in memory; the hand-off's files are not touched): 2 s of flow and
#: a mass per particle (kg) giving about one particle per release cell.
T_END_S = 2


def _demo_hand_off(out: Path, scenario: str, mesh_m: float | None) -> Path:
    wf = load_workflow(DEMO)
    options = replace(wf.output.avaframe, mesh_cell_size_m=mesh_m)
    wf = replace(
        wf,
        scenarios=tuple(s for s in wf.scenarios if s.name == scenario),
        output=replace(wf.output, formats=("avaframe",), avaframe=options),
        runout=None,
        compare_pairs=(),
    )
    return run_workflow(wf, out=out).out_dir / "avaframe" / scenario


def _com1dfa(ava: Path, tmp_path: Path, mass_per_part_kg: float) -> dict[str, Any]:
    settings = {
        "tEnd": T_END_S,
        "massPerParticleDeterminationMethod": "MPPDIR",
        "massPerPart": mass_per_part_kg,
    }
    return run_com1dfa(ava, tmp_path, settings, timeout_s=900)


def _digests(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in folder.rglob("*")
        if p.is_file()
    }


def _peak(ava: Path, kind: str) -> tuple[np.ndarray, rasterio.Affine]:
    found = sorted((ava / "Outputs" / "com1DFA" / "peakFiles").glob(f"*_{kind}.asc"))
    assert len(found) == 1, f"expected one {kind} peak file in {ava}: {found}"
    with rasterio.open(found[0]) as src:
        return src.read(1, masked=True).filled(np.nan), src.transform


@pytest.mark.parametrize(
    ("scenario", "mesh_m", "mass_per_part_kg"),
    [("hs30_nw", None, 20_000.0), ("hs40", 20.0, 100_000.0)],
    ids=["hs30_nw-as-the-demo-writes-it-5m", "hs40-mesh_cell_size_m-20"],
)
def test_com1dfa_runs_the_demo_hand_off_unmodified(
    scenario: str, mesh_m: float | None, mass_per_part_kg: float, tmp_path: Path
) -> None:
    ava = _demo_hand_off(tmp_path / "demo", scenario, mesh_m)
    ours = _digests(ava / "Inputs")
    start = time.perf_counter()
    info = _com1dfa(ava, tmp_path, mass_per_part_kg)
    wall = time.perf_counter() - start
    print(f"com1DFA on the demo's {scenario}: {info['seconds']:.1f} s ({wall:.1f} s in all)")
    assert str(info["avaframe"]).startswith("2.")
    assert info["rho"] == "300"  # the folder's own override, read by AvaFrame
    assert float(str(info["meshCellSize"])) == (mesh_m or 5.0)
    with rasterio.open(ava / "Inputs" / "dem.asc") as src:
        dem = src.read(1, masked=True).filled(np.nan)
        dem_transform = src.transform
    pft, transform = _peak(ava, "pft")
    assert pft.shape == dem.shape and transform.almost_equals(dem_transform)  # no remeshing
    flowing = np.nan_to_num(pft) > 0
    assert np.isfinite(dem[flowing]).all()  # positive flow thickness only inside the DEM
    assert 0.05 < float(np.nanmax(pft)) < 10.0
    # it released where the hand-off said: nearly every release cell flows after 2 s
    (rel,) = (ava / "Inputs" / "REL").glob("*.shp")
    _meta, _, geometry, _ = pyogrio.raw.read(rel)
    zones = shapely.from_wkb(geometry)
    release = rasterio.features.rasterize(zones, out_shape=dem.shape, transform=transform) > 0
    assert release.sum() > 5_000
    assert (flowing & release).sum() >= 0.9 * release.sum()
    pfv, _ = _peak(ava, "pfv")
    assert float(np.nanmax(pfv)) > 0.5  # and it moves
    # AvaFrame read the folder as written: it may add work files, but changed none of ours
    after = _digests(ava / "Inputs")
    assert {k: after.get(k) for k in ours} == ours
