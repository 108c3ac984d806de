"""How much memory a run needs, and whether it runs in memory or chunked (dask).

:func:`estimate_run_memory` estimates a run's peak from its workflow and the DEM's header
(before any value is read); :func:`choose_chunks` turns it into a block size, or None for an
in-memory run. A streamed in-memory run (issue 13, :mod:`hazardmap.stream_run`) keeps only
the DEM, three flags per scenario and one scenario's labels: ~23 B/cell plus 3 per extra
scenario, so it stays in memory above :data:`AUTO_CHUNK_CELLS` while it fits the budget.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

import numpy as np

from hazardmap.exceptions import ResourceError, WorkflowError
from hazardmap.fields.runout import RunoutParams, scenario_workers
from hazardmap.workflow import Scenario, Workflow

log = logging.getLogger("hazardmap.pipeline")

#: Above this many cells a run is chunked (dask) unless told otherwise (``chunks=0``).
AUTO_CHUNK_CELLS = 64_000_000

#: Block size (cells per side) of automatically chunked runs, and the smallest one chosen
#: to fit a small memory budget.
AUTO_CHUNK_SIZE = 2048
MIN_CHUNK_SIZE = 64
#: Share of the physical memory a run may use when ``[output] memory_gb`` is not given.
DEFAULT_MEMORY_SHARE = 0.6

#: Measured peak memory of an in-memory run (bytes per cell): ~35 + ~25 per scenario
#: (55 B/cell at 8192² with one scenario, benchmarks/README.md), standard layers.
BYTES_PER_CELL_BASE = 35
BYTES_PER_CELL_PER_SCENARIO = 25
#: Extra bytes per cell and scenario: the five model layers (``layers = "all"``), a τ*
#: raster (+ its layer), the trigger probability, a wind-loaded depth (+ its two layers).
BYTES_MODEL_LAYERS = 20
BYTES_TAU_RASTER = 8
BYTES_PROBABILITY = 12
BYTES_WIND_SCENARIO = 12
#: Per distinct wind setting: the Sx field and the ray kernel's working arrays.
BYTES_PER_WIND_SETTING = 20

#: Issue 13, session 4: measured peak of a streamed in-memory run (23.3 B/cell at 8192², one
#: scenario, benchmarks/results/scale.md) and what each further scenario keeps (its flags).
BYTES_STREAMED_BASE = 24
BYTES_STREAMED_PER_SCENARIO = 3
#: Session 15: a streamed run keeps the classes (uint8) of each scenario in a compared pair
#: until the change layers are written.
BYTES_STREAMED_PER_COMPARED = 1
#: Session 15: with PNGs, each scenario's map layers (classes and τ/τ*, 5 B on every k-th
#: cell; k ≥ 2 for a streamed grid: ≤ 1.25 B/cell) and what the pictures are drawn from.
BYTES_STREAMED_PNG_PER_SCENARIO = 2


@dataclass(frozen=True)
class RunMemory:
    """Estimated peak memory of a run, before any value is read."""

    cells: int
    bytes_per_cell: int
    halo: int  # cells around each block (the longest wind ray), 1 for the slope stencil
    streamed: bool = False  # an in-memory run would be streamed (its bytes_per_cell)

    @property
    def in_memory_gib(self) -> float:
        return self.cells * self.bytes_per_cell / 2**30

    def chunked_gib(self, block: int) -> float:
        """A block per core in flight, each with its halo, and its stacked layers."""
        workers = max(1, os.cpu_count() or 1)
        per_block = (block + 2 * self.halo) ** 2 * self.bytes_per_cell
        return 2 * workers * per_block / 2**30


def memory_budget_gib(memory_gb: float | None) -> float:
    """The run's budget: ``memory_gb``, else :data:`DEFAULT_MEMORY_SHARE` of physical RAM."""
    if memory_gb is not None:
        return memory_gb
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return float("inf")
    return DEFAULT_MEMORY_SHARE * total / 2**30


def _scenario_bytes(s: Scenario, all_layers: bool, uncertainty: bool) -> int:
    t = s.weak_layer.temperature
    lapse = t is not None and t.t_k is None
    return (
        BYTES_PER_CELL_PER_SCENARIO
        + BYTES_MODEL_LAYERS * all_layers
        + BYTES_TAU_RASTER * lapse
        + BYTES_PROBABILITY * uncertainty
        + BYTES_WIND_SCENARIO * (s.wind is not None)
    )


def estimate_run_memory(
    wf: Workflow, shape: tuple[int, int], cell_m: float, streamed: bool = False
) -> RunMemory:
    """Cells × (terrain + scenario layers × scenarios + wind settings) × bytes; with
    ``streamed`` (the run would be streamed in memory) the streamed run's bytes instead.

    Raises:
        WorkflowError: a wind search distance longer than the DEM's diagonal.
    """
    diagonal = float(np.hypot(*shape)) * cell_m
    winds = {s.wind.exposure_key for s in wf.scenarios if s.wind is not None}
    for key in winds:
        if key[1] > diagonal:
            raise WorkflowError(
                f"[scenario.wind] dmax_m = {key[1]:g} m is longer than the DEM's diagonal "
                f"({diagonal:.0f} m): no ray can be that long; give a shorter dmax_m"
            )
    all_layers = wf.output.layers == "all"
    per_cell = BYTES_PER_CELL_BASE + BYTES_PER_WIND_SETTING * len(winds)
    per_cell += sum(_scenario_bytes(s, all_layers, bool(wf.uncertainty)) for s in wf.scenarios)
    per_cell += runout_bytes_per_cell(wf)  # issue 16
    longest = max((k[1] for k in winds), default=0.0)
    halo = max(1, int(np.ceil(longest / cell_m)))
    est = RunMemory(shape[0] * shape[1], per_cell, halo)
    if not streamed:
        return est
    per_cell = BYTES_STREAMED_BASE + BYTES_STREAMED_PER_SCENARIO * (len(wf.scenarios) - 1)
    compared = {name for pair in wf.compare_pairs for name in pair}
    per_cell += BYTES_STREAMED_PER_COMPARED * len(compared)
    if "png" in wf.output.formats:
        per_cell += BYTES_STREAMED_PNG_PER_SCENARIO * len(wf.scenarios)
    return RunMemory(est.cells, per_cell, halo, streamed=True)


def runout_bytes_per_cell(wf: Workflow) -> int:
    """Issue 16: bytes per cell the runout adds (0 without ``[runout]``).

    Kept per scenario: the 5 runout layers (reach and exposure_class uint8, z_δ, travel
    angle and zone float32: 14 B). Once, while one scenario is routed on the whole grid (a
    chunked run gathers it): :func:`_routing_bytes_per_cell`.
    """
    if wf.runout is None:
        return 0
    return 14 * len(wf.scenarios) + _routing_bytes_per_cell(wf.runout)


def _routing_bytes_per_cell(params: RunoutParams) -> int:
    """The working memory of one scenario being routed: the float64 DEM, zone and component
    labels, the whole-grid results (~70 B), the kernel's inputs and result arrays (~100 B)
    and its output stack of 11 float64 per cell for each thread (88 B); in preview mode one
    stack, plus two int64 visit grids per thread (16 B: the paths routed ahead,
    ``kernels.runout_preview``)."""
    work_b, stack_b, visit_b = 170, 88, 16
    n = params.n_threads
    return work_b + (stack_b + visit_b * n if params.preview_mode else stack_b * n)


def runout_scenarios(wf: Workflow, shape: tuple[int, int], cell_m: float) -> int:
    """Issue 13: how many scenarios a run routes side by side: at most
    :func:`hazardmap.fields.runout.scenario_workers`, and only as many as the memory budget
    holds beside the run's estimate, which counts one (each more: its routing memory, on
    its share of the threads). 1 without ``[runout]``."""
    if wf.runout is None:
        return 1
    cells = shape[0] * shape[1]
    most = scenario_workers(wf.runout, len(wf.scenarios), cells)
    need = estimate_run_memory(wf, shape, cell_m).in_memory_gib
    room = memory_budget_gib(wf.output.memory_gb) - need
    each = cells * _routing_bytes_per_cell(wf.runout.shared(most)) / 2**30
    return max(1, min(most, 1 + int(room / each)))


def _fitting_block(est: RunMemory, budget: float) -> int:
    """The largest block (at most :data:`AUTO_CHUNK_SIZE`) whose chunked run fits."""
    block = AUTO_CHUNK_SIZE
    while block > MIN_CHUNK_SIZE and est.chunked_gib(block) > budget:
        block //= 2
    if est.chunked_gib(block) > budget:
        raise ResourceError(
            f"even chunked in {block}-cell blocks this run needs ~{est.chunked_gib(block):.2g} "
            f"GiB (halo {est.halo} cells), over the budget of {budget:.2g} GiB; raise "
            "[output] memory_gb, shorten the wind dmax_m, or map fewer scenarios per run"
        )
    return block


def choose_chunks(est: RunMemory, chunks: int | None, memory_gb: float | None = None) -> int | None:
    """Block size of a run from its memory estimate, or None for in memory.

    ``chunks`` given: that block size (0: in memory), refused when over the budget; else
    chunked when the in-memory estimate exceeds the budget or above
    :data:`AUTO_CHUNK_CELLS` cells (unless the run is streamed), in the largest block that
    fits.

    Raises:
        ResourceError: the forced (or the only possible) path does not fit the budget.
    """
    budget = memory_budget_gib(memory_gb)
    if chunks == 0 and est.in_memory_gib > budget:
        raise ResourceError(
            f"in memory this run needs ~{est.in_memory_gib:.2g} GiB ({est.cells} cells x "
            f"{est.bytes_per_cell} B), over the budget of {budget:.2g} GiB; run it chunked "
            "(--chunk-size 1024, or no --chunk-size), or raise [output] memory_gb"
        )
    if chunks is not None:
        if chunks and est.chunked_gib(chunks) > budget:
            raise ResourceError(
                f"in {chunks}-cell blocks this run needs ~{est.chunked_gib(chunks):.2g} GiB, "
                f"over the budget of {budget:.2g} GiB; use smaller blocks (--chunk-size) or raise "
                "[output] memory_gb"
            )
        return chunks or None
    if est.in_memory_gib <= budget and (est.cells <= AUTO_CHUNK_CELLS or est.streamed):
        return None
    log.info(
        "in memory this run would need ~%.1f GiB (budget %.1f GiB): chunked",
        est.in_memory_gib,
        budget,
    )
    return _fitting_block(est, budget)


#: Bytes per cell of generating a synthetic DEM (float64 surface + float32 copy), in memory.
BYTES_SYNTHETIC = 12


def check_synthetic_fits(cells: int, memory_gb: float | None) -> None:
    """A synthetic DEM is generated whole, in memory, even for a chunked run."""
    budget = memory_budget_gib(memory_gb)
    need = cells * BYTES_SYNTHETIC / 2**30
    if need > budget:
        raise ResourceError(
            f"[dem] synthetic of {cells} cells needs ~{need:.2g} GiB to generate, over the "
            f"budget of {budget:.2g} GiB; give a smaller [dem] size"
        )
