"""Small pages where the VM's balloon reports free huge pages (issue 13, session 7)."""

from __future__ import annotations

import mmap
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hazardmap.kernels import pages

#: A balloon (device 0x0005) with VIRTIO_BALLOON_F_REPORTING (bit 5) and without it.
REPORTING = "0110010100000000000000000000000010"
NO_REPORTING = "0110000000000000000000000000000010"


def _sysfs(
    root: Path, *, order: str | None = "9", huge: str | None = "2097152", devices: dict[str, str]
) -> Path:
    """A fake /sys with the files pages.reports_free_pages reads."""
    if order is not None:
        p = root / "module/page_reporting/parameters/page_reporting_order"
        p.parent.mkdir(parents=True)
        p.write_text(order + "\n")
    if huge is not None:
        p = root / "kernel/mm/transparent_hugepage/hpage_pmd_size"
        p.parent.mkdir(parents=True)
        p.write_text(huge + "\n")
    for i, (device, features) in enumerate(devices.items()):
        d = root / f"bus/virtio/devices/virtio{i}"
        d.mkdir(parents=True)
        (d / "device").write_text(device + "\n")
        (d / "features").write_text(features + "\n")
    return root


def test_a_reporting_balloon_is_found(tmp_path: Path) -> None:
    root = _sysfs(tmp_path, devices={"0x0002": REPORTING, "0x0005": REPORTING})
    assert pages.reports_free_pages(root)


@pytest.mark.parametrize(
    ("kwargs", "why"),
    [
        ({"devices": {"0x0005": NO_REPORTING}}, "balloon without free page reporting"),
        ({"devices": {"0x0002": REPORTING}}, "a block device's bit 5 is another feature"),
        ({"devices": {}}, "no virtio device (a machine of its own)"),
        ({"order": "10", "devices": {"0x0005": REPORTING}}, "reports only blocks > a huge page"),
        ({"order": None, "devices": {"0x0005": REPORTING}}, "kernel without page reporting"),
        ({"huge": None, "devices": {"0x0005": REPORTING}}, "kernel without THP"),
        ({"order": "x", "devices": {"0x0005": REPORTING}}, "unreadable order"),
    ],
)
def test_no_reporting_keeps_huge_pages(tmp_path: Path, kwargs: dict[str, Any], why: str) -> None:
    assert not pages.reports_free_pages(_sysfs(tmp_path, **kwargs)), why


def test_an_empty_sysfs_reports_nothing(tmp_path: Path) -> None:
    assert not pages.reports_free_pages(tmp_path / "absent")


@pytest.fixture(autouse=True)
def _huge_pages_on() -> Iterator[None]:
    """numpy asking for huge pages before each test (whatever this machine's default), so
    that switching them off shows; the setting restored after."""
    setter = np._core.multiarray._set_madvise_hugepage  # type: ignore[attr-defined]
    previous = setter(True)
    yield
    setter(previous)


def _huge() -> bool:
    return bool(np._core.multiarray._get_madvise_hugepage())  # type: ignore[attr-defined]


def test_small_pages_switches_numpy_and_restores_it() -> None:
    before = _huge()
    with pages.small_pages(enabled=True):
        assert not _huge()
        with pages.small_pages(enabled=True):  # nested: still off, restored to off
            assert not _huge()
        assert not _huge()
    assert _huge() == before
    with pages.small_pages(enabled=False):
        assert _huge() == before


def test_small_pages_restores_on_error() -> None:
    before = _huge()
    with pytest.raises(RuntimeError), pages.small_pages(enabled=True):
        raise RuntimeError("boom")
    assert _huge() == before


def test_the_users_numpy_setting_wins(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NUMPY_MADVISE_HUGEPAGE", "1")
    pages.prefer_small_pages.cache_clear()
    try:
        assert not pages.prefer_small_pages()
    finally:
        monkeypatch.delenv("NUMPY_MADVISE_HUGEPAGE")
        pages.prefer_small_pages.cache_clear()


def test_entry_points_run_on_small_pages(monkeypatch: pytest.MonkeyPatch) -> None:
    """map_hazard and run_workflow compute inside small_pages (where it applies)."""
    import hazardmap.mapping.core as core
    import hazardmap.pipeline as pipeline
    from hazardmap.synthetic import synthetic_dem

    seen: list[bool] = []

    def spy(*args: object, **kwargs: object) -> None:
        seen.append(_huge())
        raise RuntimeError("stop here")

    monkeypatch.setattr(pages, "prefer_small_pages", lambda: True)
    monkeypatch.setattr(core, "_make_run", spy)
    monkeypatch.setattr(pipeline, "check_target", spy)
    before = _huge()
    with pytest.raises(RuntimeError, match="stop here"):
        core.map_hazard(synthetic_dem("plane", (8, 8)), {"s": 0.5})
    with pytest.raises(RuntimeError, match="stop here"):
        pipeline.run_workflow(object(), Path("unused"), overwrite=True)  # type: ignore[arg-type]
    assert seen == [False, False] and _huge() == before


def _resident_bytes() -> int:
    """This process's resident set (Linux ``/proc/self/statm``, pages)."""
    return int(Path("/proc/self/statm").read_text().split()[1]) * pages.PAGE_BYTES


def _populating() -> bool:
    probe = np.empty(1 << 20, np.uint8)
    return pages.populate(probe)


needs_populate = pytest.mark.skipif(
    not Path("/proc/self/statm").exists() or not _populating(),
    reason="MADV_POPULATE_WRITE needs Linux 5.14+",
)


@needs_populate
def test_populate_faults_pages_in_without_writing() -> None:
    """The pages of a fresh array become resident; values written before stay as they are."""
    before = _resident_bytes()
    a = np.empty(64 << 20, np.uint8)
    a[:4096] = 7  # one page written before
    assert pages.populate(a)
    assert _resident_bytes() - before >= (64 << 20) - 2 * pages.PAGE_BYTES  # the edges
    assert (a[:4096] == 7).all()


@needs_populate
def test_populate_all_faults_every_part_in_and_keeps_values() -> None:
    """populate_all on 2 threads: every array resident, values written before unchanged;
    arrays that cannot be faulted in (strided) are left alone."""
    # fresh anonymous maps: numpy's empty may reuse heap memory another test left resident
    maps = [mmap.mmap(-1, 32 << 20) for _ in range(3)]
    arrays = [np.frombuffer(m, np.float32) for m in maps]
    before = _resident_bytes()
    for i, a in enumerate(arrays):
        a[:1024] = i + 0.5
    pages.populate_all([*arrays, np.empty((64, 4096), np.uint8)[:, ::2]], threads=2)
    assert _resident_bytes() - before >= 3 * (32 << 20) - 6 * pages.PAGE_BYTES
    for i, a in enumerate(arrays):
        assert (a[:1024] == i + 0.5).all()


def test_populate_refuses_what_it_cannot_fault_in() -> None:
    """Non-contiguous or sub-page arrays: nothing done, False."""
    assert not pages.populate(np.empty((64, 4096), np.uint8)[:, ::2])
    assert not pages.populate(np.empty(16, np.uint8))


def test_map_hazard_faults_its_fresh_layers_in_first(monkeypatch: pytest.MonkeyPatch) -> None:
    """map_hazard (fused, in memory) hands every fresh layer to populate before the kernels
    write it: terrain (slope, aspect), each scenario's seven layers and W/F grids, the
    labels. The layers equal those of one call per scenario."""
    import hazardmap.mapping.core as core
    from hazardmap.synthetic import synthetic_dem

    seen: list[int] = []
    real = pages.populate

    def spy(array: Any) -> bool:
        seen.append(array.nbytes)
        return real(array)

    monkeypatch.setattr(pages, "populate", spy)
    dem = synthetic_dem("bowl", (96, 80))
    depths = {"a": 0.3, "b": 0.6, "c": 0.9}
    ds = core.map_hazard(dem, depths)
    cells = 96 * 80
    # terrain 8 B, per scenario 4 float32 + 3 uint8 layers + W and F (1 B each), labels 4 B
    assert sum(seen) == cells * (8 + 3 * (16 + 3 + 2) + 4)
    layers = ("snow_depth", "slab_thickness", "shear_stress", "stress_ratio")
    layers += ("triggerable", "remote_trigger", "hazard_class")
    for name, depth in depths.items():
        one = core.map_hazard(dem, {name: depth})
        for layer in layers:
            np.testing.assert_array_equal(ds[layer].sel(scenario=name), one[layer].isel(scenario=0))
