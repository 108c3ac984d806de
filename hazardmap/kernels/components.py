"""Connected components of a scenario's collapse domain W (issue 13): the labels
(``scipy.ndimage.label``), which of them hold a triggerable cell, and when a scenario may
reuse another's. Split from :mod:`hazardmap.kernels.fused` (session 9), whose strips and
scenario arrays they use.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hazardmap.kernels import fused_nb as nb
from hazardmap.kernels.fused import Param, ScenarioArrays, ScenarioParams, run_strips
from hazardmap.kernels.pages import populate_all

Bool = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Components:
    """Connected components of a collapse domain W; a scenario with the same W reuses them."""

    domain: Bool  #: a copy of W
    connectivity: int  #: 4 or 8
    labels: npt.NDArray[np.int32]  #: 1..n in W, 0 outside
    n: int  #: number of components
    #: W is every cell with a slope (:func:`domain_is_sloped`): another such scenario on the
    #: same slope grid has this W without comparing the grids
    sloped: bool = False

    def hits(self, s: ScenarioArrays, threads: int | None = None) -> Bool:
        """Per label: does the component hold a triggerable cell of ``s``? (label 0: False).

        Each thread marks its own array (no shared writes); they are OR-ed at the end. Once
        one thread has marked every component the other strips are skipped (a uniform
        depth's W is usually one or a few components, all holding T cells)."""
        per_thread: dict[int, Bool] = {}
        marked: dict[int, int] = {}  #: per thread: how many labels its array holds
        done: list[bool] = []

        def strip(r0: int, r1: int) -> None:
            if done:
                return
            me = threading.get_ident()
            hit = per_thread.setdefault(me, np.zeros(self.n + 1, dtype=bool))
            rows = slice(r0, r1)
            marked[me] = nb.mark_hits(
                self.labels[rows], s.triggerable[rows], hit, marked.get(me, 0)
            )
            if marked[me] >= self.n:
                done.append(True)

        ny, nx = self.labels.shape
        run_strips(strip, ny, nx, threads)
        marks = list(per_thread.values()) or [np.zeros(self.n + 1, dtype=bool)]
        hit = np.logical_or.reduce(marks) if len(marks) > 1 else marks[0]
        hit[0] = False
        return hit


def _every_strip(
    test: Callable[[int, int], bool], shape: tuple[int, ...], threads: int | None
) -> bool:
    """Whether ``test(r0, r1)`` holds for every row strip (threads; none after a failure)."""
    failed: list[bool] = []

    def strip(r0: int, r1: int) -> None:
        if not failed and not test(r0, r1):
            failed.append(True)

    run_strips(strip, shape[0], shape[1], threads)
    return not failed


def same_cells(a: Bool, b: Bool, threads: int | None = None) -> bool:
    """``np.array_equal(a, b)`` of two grids of one shape, compared by row strips in threads."""
    same = lambda r0, r1: np.array_equal(a[r0:r1], b[r0:r1])  # noqa: E731
    return a.shape == b.shape and _every_strip(same, a.shape, threads)


def every_cell(mask: Bool, threads: int | None = None) -> bool:
    """``mask.all()`` of a grid, by row strips in threads (none after a strip with False)."""
    return _every_strip(lambda r0, r1: bool(mask[r0:r1].all()), mask.shape, threads)


def domain_is_sloped(depth_m: Param, params: ScenarioParams) -> bool:
    """Whether :func:`scenario_into` gives W = every cell with a (finite) slope: a uniform
    finite depth of at least the minimum with a uniform τ* (W = valid ∧ h_∥ ≥ minimum)."""
    if np.ndim(depth_m) or np.ndim(params.tau_star_pa):
        return False
    d = np.float32(depth_m)
    return bool(np.isfinite(d)) and float(d) >= nb.compare_value(params.min_depth_m)


def label_components(
    s: ScenarioArrays,
    connectivity: int = 8,
    previous: Components | None = None,
    *,
    copy_domain: bool = True,
    reuse_labels: bool = False,
    sloped: bool = False,
) -> tuple[Components, Bool]:
    """Components of W (``scipy.ndimage.label``) and which of them hold a T cell.

    As ``kernels.connectivity.components_with_trigger``, as ``(components, hit)`` for
    :func:`classes_into` to look up strip by strip (no full-grid int64 copy of the labels).
    ``previous`` (another scenario's) is reused when its W is this W (uniform depths above
    the minimum all give W = the valid cells; labelling is most of a scenario's cost).
    ``copy_domain=False``: they keep ``s.domain``, not a copy (1 B/cell);
    ``reuse_labels=True``: a ``previous`` not reused gives its label grid (no fresh pages);
    ``sloped``: W is every cell with a slope (:func:`domain_is_sloped`), as ``previous``'s
    W if it was too (same slope grid: the caller's promise): reused without comparing."""
    from scipy import ndimage  # lazy: scipy costs ~0.2 s to import

    from hazardmap.kernels.connectivity import structure

    same = previous is not None and previous.connectivity == connectivity
    if previous is not None and same and previous.domain.shape == s.domain.shape:
        if (sloped and previous.sloped) or same_cells(previous.domain, s.domain):
            return previous, previous.hits(s)
    labels = previous.labels if previous is not None and reuse_labels else None
    if labels is None or labels.shape != s.domain.shape:
        labels = np.empty(s.domain.shape, np.int32)
        populate_all((labels,))  # scipy labels on one core (session 8)
    if every_cell(s.domain):  # one component, scipy's labels without its pass (session 9)
        run_strips(lambda r0, r1: labels[r0:r1].fill(1), *labels.shape)
        n = 1
    else:
        st = structure(8 if connectivity == 8 else 4)
        n = int(ndimage.label(s.domain, structure=st, output=labels))
    domain = s.domain.copy() if copy_domain else s.domain
    comp = Components(domain, connectivity, labels, n, sloped)
    return comp, comp.hits(s)
