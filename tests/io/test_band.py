"""io/band.ValueStats.of_raw: the two-reduction path for finite DEMs (issue 13) gives what
the full-mask path gives, and is not taken where a value is NaN, infinite or huge."""

from __future__ import annotations

import numpy as np
import pytest

from hazardmap.io.band import BandHeader, ValueStats


def _header() -> BandHeader:
    return BandHeader.__new__(BandHeader)  # only to_metres is used: scale 1, offset 0


@pytest.fixture(autouse=True)
def _unit_header(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(BandHeader, "to_metres", lambda self, v: float(v))


def _cases() -> list[np.ma.MaskedArray]:
    rng = np.random.default_rng(5)
    z = rng.uniform(500, 3000, (60, 40)).astype(np.float32)
    with_sentinel = z.copy()
    with_sentinel[3, 4] = -9999.0  # a sentinel stored as a value (not declared nodata)
    with_sentinel[5, 6] = 600.0
    nan, inf, huge = z.copy(), z.copy(), z.copy()
    nan[1, 1], inf[2, 2], huge[4, 4] = np.nan, np.inf, 3.4e38
    masked = np.ma.masked_array(with_sentinel, mask=np.zeros(z.shape, bool))
    masked.mask[10:12, :] = True
    arrays = [z, with_sentinel, nan, inf, huge, z.astype(np.float64), (z * 10).astype(np.int16)]
    return [np.ma.masked_array(a, mask=np.ma.nomask) for a in arrays] + [masked]


def test_of_raw_fast_path_equals_the_full_checks(monkeypatch: pytest.MonkeyPatch) -> None:
    header = _header()
    fast = [ValueStats.of_raw(raw, header) for raw in _cases()]
    monkeypatch.setattr(ValueStats, "_of_finite", staticmethod(lambda valid, header: None))
    full = [ValueStats.of_raw(raw, header) for raw in _cases()]
    for a, b in zip(fast, full, strict=True):
        assert a.n_inf == b.n_inf and a.n_sentinel == b.n_sentinel and a.n_huge == b.n_huge
        assert (a.n_valid, a.lo, a.hi) == (b.n_valid, b.lo, b.hi)
        assert np.isnan(a.huge_example) == np.isnan(b.huge_example)
    assert fast[1].n_sentinel == (1, 0) and fast[3].n_inf == 1 and fast[4].n_huge == 1


def test_of_finite_declines_what_it_cannot_see() -> None:
    header = _header()
    for values in (np.array([1.0, np.nan]), np.array([1.0, np.inf]), np.array([2e30, 1.0])):
        assert ValueStats._of_finite(values, header) is None
    assert ValueStats._of_finite(np.array([1, 2]), header) is None  # integers: full path
    stats = ValueStats._of_finite(np.array([-9999.0, 5.0], np.float32), header)
    assert stats is not None and stats.n_sentinel == (1, 0) and stats.lo == -9999.0
