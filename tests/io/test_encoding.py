"""Float grids as stored: the compiled fill pass gives numpy's cast-and-fill, bit for bit."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from hazardmap.io.encoding import filled
from hazardmap.io.geotiff import FLOAT_NODATA


def _numpy(values: npt.NDArray[np.floating], nonfinite: bool) -> npt.NDArray[np.float32]:
    with np.errstate(over="ignore"):
        out = values.astype(np.float32)
    bad = ~np.isfinite(values) if nonfinite else np.isnan(values)
    np.copyto(out, np.float32(FLOAT_NODATA), where=bad)
    return out


@pytest.mark.parametrize("dtype", ["<f4", "<f8", ">f4", "<f2"])
@pytest.mark.parametrize("nonfinite", [True, False])
@pytest.mark.parametrize("contiguous", [True, False])
def test_filled__float32_as_numpy_cast_and_fill(
    dtype: str, nonfinite: bool, contiguous: bool
) -> None:
    """NaN, ±inf, −0.0, subnormals and (float64) values beyond float32's range that the
    cast makes infinite: the same float32 bits as numpy's three passes."""
    rng = np.random.default_rng(6)
    values = (rng.standard_normal((3, 40, 31)) * 1e3).astype(dtype)
    specials = [np.nan, np.inf, -np.inf, -0.0, 1e-42, 1e300 if dtype == "<f8" else 1.0]
    values.reshape(-1)[: len(specials)] = specials
    if not contiguous:
        values = values[:, ::2, 1:]
    got = filled(values, np.float32, FLOAT_NODATA, nonfinite=nonfinite)
    ref = _numpy(values, nonfinite)
    assert got.dtype == np.float32 and got.shape == values.shape
    np.testing.assert_array_equal(got.view(np.uint32), ref.view(np.uint32))
    if contiguous:  # +inf at flat index 1: filled only where non-finite values are
        assert got.reshape(-1)[1] == (np.float32(FLOAT_NODATA) if nonfinite else np.inf)
