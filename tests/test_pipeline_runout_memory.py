"""Issue 16: the run's memory estimate counts the runout (pipeline.runout_bytes_per_cell)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from hazardmap.fields.runout import SIDE_BY_SIDE_CELLS
from hazardmap.kernels.runout import available_threads
from hazardmap.pipeline import estimate_run_memory, runout_bytes_per_cell
from hazardmap.workflow import load_workflow

WF = """
[dem]
synthetic = "valley"
size = [30, 40]
cell_size_m = 10.0

[[scenario]]
name = "a"
depth_m = 0.4

[[scenario]]
name = "b"
depth_m = 0.6

[output]
dir = "out"
"""


def test_memory__runout_adds_layers_per_scenario_and_a_stack_per_thread(
    write_workflow: Callable[..., Path],
) -> None:
    plain = load_workflow(write_workflow(WF, "plain.toml"))
    one = load_workflow(write_workflow(WF + "[runout]\nthreads = 1\n", "one.toml"))
    two = load_workflow(write_workflow(WF + "[runout]\nthreads = 2\n", "two.toml"))
    every = load_workflow(write_workflow(WF + "[runout]\nthreads = 0\n", "all.toml"))
    assert runout_bytes_per_cell(plain) == 0
    base = estimate_run_memory(plain, (300, 400), 5.0)
    with_one = estimate_run_memory(one, (300, 400), 5.0)
    # 2 scenarios x 14 B of layers + 170 B of work arrays + one 88 B output stack
    assert with_one.bytes_per_cell - base.bytes_per_cell == 2 * 14 + 170 + 88
    assert with_one.in_memory_gib > base.in_memory_gib
    assert with_one.chunked_gib(256) > base.chunked_gib(256)
    assert runout_bytes_per_cell(two) - runout_bytes_per_cell(one) == 88
    assert runout_bytes_per_cell(every) == runout_bytes_per_cell(one) + 88 * (
        available_threads() - 1
    )


def test_memory__preview_mode_one_stack_and_a_visit_grid_per_thread(
    write_workflow: Callable[..., Path],
) -> None:
    """Session 4: preview mode folds every path into one stack; two visit grids per thread."""
    one = load_workflow(write_workflow(WF + "[runout]\npreview_mode = true\n", "p1.toml"))
    two = load_workflow(
        write_workflow(WF + "[runout]\npreview_mode = true\nthreads = 2\n", "p2.toml")
    )
    assert runout_bytes_per_cell(one) == 2 * 14 + 170 + 88 + 16
    assert runout_bytes_per_cell(two) - runout_bytes_per_cell(one) == 16


def test_memory__scenarios_routed_side_by_side_each_hold_their_work_arrays(
    write_workflow: Callable[..., Path],
) -> None:
    """Issue 13: on a small grid the two scenarios are routed side by side, one thread each:
    two sets of work arrays and stacks; a grid over SIDE_BY_SIDE_CELLS routes one at a time."""
    two = load_workflow(write_workflow(WF + "[runout]\nthreads = 2\n", "two.toml"))
    one = load_workflow(write_workflow(WF + "[runout]\nthreads = 1\n", "one.toml"))
    small, large = 300 * 400, SIDE_BY_SIDE_CELLS + 1
    assert runout_bytes_per_cell(two, small) == 2 * 14 + 2 * (170 + 88)
    assert runout_bytes_per_cell(two, large) == runout_bytes_per_cell(two)
    assert runout_bytes_per_cell(one, small) == runout_bytes_per_cell(one)
    with_two = estimate_run_memory(two, (300, 400), 5.0)
    plain = estimate_run_memory(load_workflow(write_workflow(WF, "plain.toml")), (300, 400), 5.0)
    assert with_two.bytes_per_cell - plain.bytes_per_cell == 2 * 14 + 2 * (170 + 88)
