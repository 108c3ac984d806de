"""Issue 13, session 4: the memory estimate knows the streamed in-memory run
(hazardmap.run_memory): a streamable run above AUTO_CHUNK_CELLS stays in memory while it
fits the budget, others still go chunked."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from hazardmap.run_memory import (
    AUTO_CHUNK_CELLS,
    BYTES_STREAMED_BASE,
    BYTES_STREAMED_PER_COMPARED,
    BYTES_STREAMED_PER_SCENARIO,
    BYTES_STREAMED_PNG_PER_SCENARIO,
    choose_chunks,
    estimate_run_memory,
)
from hazardmap.stream_run import streamable
from hazardmap.workflow import load_workflow

WF = """
[dem]
path = "dem.tif"

[[scenario]]
name = "a"
depth_m = 0.4

[[scenario]]
name = "b"
depth_m = 0.6

[compare]
pairs = []

[output]
dir = "out"
formats = ["netcdf", "geotiff"]
"""


def test_streamed_run_stays_in_memory_above_the_auto_chunk_size(
    write_workflow: Callable[..., Path],
) -> None:
    wf = load_workflow(write_workflow(WF, "wf.toml"))
    assert streamable(wf)
    shape = (8192, 8192)
    assert shape[0] * shape[1] > AUTO_CHUNK_CELLS
    plain = estimate_run_memory(wf, shape, 5.0)
    streamed = estimate_run_memory(wf, shape, 5.0, streamed=True)
    assert streamed.bytes_per_cell == BYTES_STREAMED_BASE + BYTES_STREAMED_PER_SCENARIO
    assert streamed.bytes_per_cell < plain.bytes_per_cell
    assert choose_chunks(plain, None, memory_gb=64.0) is not None  # above 64M cells: chunked
    assert choose_chunks(streamed, None, memory_gb=64.0) is None  # streamed: in memory
    # the budget still decides: 67M cells x 27 B = 1.7 GiB
    assert choose_chunks(streamed, None, memory_gb=1.0) is not None


def test_compared_scenarios_are_streamed_and_their_classes_counted(
    write_workflow: Callable[..., Path],
) -> None:
    """Session 15: the default pairs (b against a) no longer stop streaming; the streamed
    run keeps both scenarios' classes (1 B/cell each) for the change layer."""
    wf = load_workflow(write_workflow(WF.replace("[compare]\npairs = []\n", ""), "wf.toml"))
    assert wf.compare_pairs == (("a", "b"),)
    assert streamable(wf)
    streamed = estimate_run_memory(wf, (8192, 8192), 5.0, streamed=True)
    expected = BYTES_STREAMED_BASE + BYTES_STREAMED_PER_SCENARIO + 2 * BYTES_STREAMED_PER_COMPARED
    assert streamed.bytes_per_cell == expected


def test_pictures_of_a_streamed_run_are_counted(write_workflow: Callable[..., Path]) -> None:
    """Session 15: PNGs no longer stop streaming; each scenario's map layers are counted."""
    text = WF.replace('formats = ["netcdf", "geotiff"]', 'formats = ["netcdf", "png"]')
    wf = load_workflow(write_workflow(text, "wf.toml"))
    assert streamable(wf)
    streamed = estimate_run_memory(wf, (8192, 8192), 5.0, streamed=True)
    expected = BYTES_STREAMED_BASE + BYTES_STREAMED_PER_SCENARIO
    assert streamed.bytes_per_cell == expected + 2 * BYTES_STREAMED_PNG_PER_SCENARIO
