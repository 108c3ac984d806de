"""Issue 16: the run's memory estimate counts the runout (pipeline.runout_bytes_per_cell)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from hazardmap.fields.runout import SIDE_BY_SIDE_CELLS
from hazardmap.kernels.runout import available_threads
from hazardmap.pipeline import (
    estimate_run_memory,
    map_workflow,
    runout_bytes_per_cell,
    runout_scenarios,
)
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


def test_runout_scenarios__side_by_side_as_far_as_the_budget_holds(
    write_workflow: Callable[..., Path],
) -> None:
    """Issue 13: the estimate counts one scenario being routed; a run routes more side by
    side only while the budget holds each one's routing memory (258 B/cell on one thread)."""
    two = load_workflow(write_workflow(WF + "[runout]\nthreads = 2\n", "two.toml"))
    shape = (300, 400)
    need = estimate_run_memory(two, shape, 5.0).in_memory_gib
    each = 300 * 400 * (170 + 88) / 2**30
    assert runout_scenarios(two, shape, 5.0) == 2  # the default budget: a share of the RAM
    roomy = replace(two, output=replace(two.output, memory_gb=need + 1.01 * each))
    tight = replace(two, output=replace(two.output, memory_gb=need + 0.99 * each))
    assert runout_scenarios(roomy, shape, 5.0) == 2
    assert runout_scenarios(tight, shape, 5.0) == 1
    side = int(SIDE_BY_SIDE_CELLS**0.5) + 1
    assert runout_scenarios(two, (side, side), 5.0) == 1  # a large grid: one at a time
    one = load_workflow(write_workflow(WF + "[runout]\nthreads = 1\n", "one.toml"))
    assert runout_scenarios(one, shape, 5.0) == 1
    assert runout_scenarios(load_workflow(write_workflow(WF, "plain.toml")), shape, 5.0) == 1


def test_map_workflow__routes_side_by_side_only_within_the_budget(
    write_workflow: Callable[..., Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    import hazardmap.mapping.core as core

    seen: list[str] = []
    routed = core.runout_dataset

    def spy(*args: Any) -> Any:
        seen.append(threading.current_thread().name)
        return routed(*args)

    monkeypatch.setattr(core, "runout_dataset", spy)
    two = load_workflow(write_workflow(WF + "[runout]\nthreads = 2\n", "two.toml"))
    map_workflow(two)
    assert len(seen) == 2 and all(name.startswith("runout") for name in seen)
    seen.clear()
    need = estimate_run_memory(two, (30, 40), 10.0).in_memory_gib
    tight = replace(two, output=replace(two.output, memory_gb=need * 1.001))
    map_workflow(tight)
    assert seen == ["MainThread", "MainThread"]
