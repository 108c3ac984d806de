"""Issue 16, session 4: com4FlowPy's preview mode (hazardmap.kernels.runout, ``preview``).

A release cell that the path of an earlier (higher) release cell reached with z_δ > 0 is
dropped from the list and not routed; the loop index goes on in the shortened list, as in
com4FlowPy (the comparison with com4FlowPy itself is in test_runout_com4flowpy.py). On
several threads the next candidates are routed side by side and taken in the serial order,
so every thread count gives the serial result bit for bit.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from test_runout_speed import CELL_M, assert_bit_identical, bowl_slope

from hazardmap.kernels import runout_preview
from hazardmap.kernels.runout import release_order, runout
from hazardmap.kernels.runout_core import Store
from hazardmap.kernels.runout_skip import kth_listed, listed_tree, unlist


def test_listed_tree__kth_of_the_cells_still_listed() -> None:
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 64, 100):
        tree, left = listed_tree(n), list(range(n))
        while left:
            for k in range(len(left) + 1):
                assert kth_listed(tree, k) == (left[k] if k < len(left) else -1)
            unlist(tree, left.pop(int(rng.integers(len(left)))))
        assert kth_listed(tree, 0) == -1


def test_preview__drops_cells_reached_from_above() -> None:
    z, rel = bowl_slope()
    full = runout(z, rel, CELL_M)
    prev = runout(z, rel, CELL_M, preview=True)
    n_rel = int((rel > 0).sum())
    assert 0 < prev.routed.sum() < n_rel / 2
    # the highest release cell is always routed; every dropped cell lies in an earlier path
    rows, cols, _ = release_order(z, rel)
    assert prev.routed[rows[0], cols[0]]
    dropped = (rel > 0) & ~prev.routed
    assert (prev.z_delta_m[dropped] > 0).all()
    # fewer, otherwise identical paths: reach and z_delta can only shrink
    assert not (prev.reach & ~full.reach).any()
    both = prev.reach
    assert (prev.z_delta_m[both] <= full.z_delta_m[both]).all()
    assert (prev.reach & full.reach).sum() / full.reach.sum() > 0.9


@pytest.mark.parametrize("dominance", [0.0, 0.3])
def test_preview__bit_identical_for_any_thread_count(dominance: float) -> None:
    z, rel = bowl_slope()
    one = runout(z, rel, CELL_M, preview=True, dominance_flux=dominance)
    for n in (2, 3, 5):
        got = runout(z, rel, CELL_M, preview=True, n_threads=n, dominance_flux=dominance)
        assert_bit_identical(one, got)
        np.testing.assert_array_equal(one.routing_flux_sum, got.routing_flux_sum)


def test_preview__slots_grow_when_a_path_outgrows_them(monkeypatch: pytest.MonkeyPatch) -> None:
    z, rel = bowl_slope()
    one = runout(z, rel, CELL_M, preview=True)
    monkeypatch.setattr(runout_preview, "SLOT_VISITS", 8)  # every path needs a larger slot
    assert_bit_identical(one, runout(z, rel, CELL_M, preview=True, n_threads=2))


def _ahead_with_worker(
    run: runout_preview.RouteFn,
) -> tuple[runout_preview._Ahead, threading.Thread]:
    ahead = runout_preview._Ahead(4, (3, 3), run)
    worker = threading.Thread(target=ahead.work)
    worker.start()
    return ahead, worker


def test_ahead__paths_taken_in_order_whoever_routes_them() -> None:
    routed: list[int] = []

    def run(c: int, slot: runout_preview.Slot) -> tuple[Store, int]:
        routed.append(c)
        return slot[0], 10 * c + 1

    ahead, worker = _ahead_with_worker(run)
    try:
        ahead.refresh(np.array([0, 1, 2, 3]), [])
        ahead.refresh(np.array([4]), [2])  # cell 2 will not be routed by the loop
        got = [ahead.take(c)[1] for c in (0, 1, 3)]
    finally:
        ahead.close()
        worker.join()
    assert got == [1, 11, 31]
    assert sorted(set(routed)) == sorted(routed)  # no path routed twice


def test_ahead__a_failing_path_raises_in_the_main_thread() -> None:
    def run(c: int, slot: runout_preview.Slot) -> tuple[Store, int]:
        if c == 1:
            raise RuntimeError("path 1 failed")
        return slot[0], 1

    ahead, worker = _ahead_with_worker(run)
    try:
        ahead.refresh(np.array([0, 1, 2]), [])
        with pytest.raises(RuntimeError, match="path 1 failed"):
            for c in (0, 1, 2):
                ahead.take(c)
    finally:
        ahead.close()
        worker.join()
