"""The fused hillshade (issue 13) against ``kernels.terrain.hillshade``: the same bits."""

from __future__ import annotations

import numpy as np
import pytest

from hazardmap.kernels import fused as kfused
from hazardmap.kernels.fused_shade import hillshade_into
from hazardmap.kernels.terrain import hillshade


def _terrain(ny: int = 90, nx: int = 70) -> np.ndarray:
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:ny, 0:nx]
    z = 1800 + 120 * np.sin(xx / 9.0) * np.cos(yy / 11.0) + rng.normal(0, 2, (ny, nx))
    z = z.astype(np.float32)
    z[30:33, 10:14] = np.nan  # nodata inside
    z[0, 0] = np.nan  # and at a corner
    z[60:66, :] = 1500.0  # flat rows: gradient 0
    return z


@pytest.mark.parametrize("per_row_dx", [False, True])
def test_hillshade_into_is_the_reference(monkeypatch: pytest.MonkeyPatch, per_row_dx: bool) -> None:
    z = _terrain()
    dx = np.linspace(4.0, 6.0, z.shape[0]) if per_row_dx else 5.0
    monkeypatch.setattr(kfused, "STRIP_CELLS", 13 * 70)  # strips of 13 rows
    out = np.empty(z.shape, np.float32)
    hillshade_into(z, dx, 5.0, out, threads=2)
    ref = hillshade(z, dx, 5.0)
    np.testing.assert_array_equal(out, ref)  # NaN where NaN
    finite = ref[np.isfinite(ref)]
    assert finite.size > 6000 and finite.min() >= 0 and finite.max() <= 1 and np.ptp(finite) > 0.3


def test_hillshade_of_a_block_with_halo_is_the_whole_grids() -> None:
    z = _terrain()
    ref = hillshade(z, 5.0, 5.0)
    r0, r1 = 29, 61  # a block of rows with a one-row halo above and below
    block = np.empty((r1 - r0, z.shape[1]), np.float32)
    hillshade_into(z[r0 - 1 : r1 + 1], 5.0, 5.0, block, kfused.Halo(top=True, bottom=True))
    np.testing.assert_array_equal(block, ref[r0:r1])


def test_hillshade_into_checks_its_output() -> None:
    with pytest.raises(ValueError, match="float32 of shape"):
        hillshade_into(_terrain(), 5.0, 5.0, np.empty((3, 3), np.float32))
