"""Fused block kernels: bit-identical to the one-quantity kernels, whole grids and blocks."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
import xarray as xr

from hazardmap.fields.grid import CellSizes
from hazardmap.fields.hazard import ConnectivityParams, scenario_arrays
from hazardmap.kernels import components, fused
from hazardmap.kernels import connectivity as kconn
from hazardmap.kernels import terrain as kt
from tests.kernels.terrain_cases import hills

F32 = npt.NDArray[np.float32]


@pytest.fixture(autouse=True)
def _small_strips(monkeypatch: pytest.MonkeyPatch) -> None:
    """Strips of a few rows, so every test crosses many strip borders (and threads)."""
    monkeypatch.setattr(fused, "STRIP_CELLS", 200)


def _dem(ny: int, nx: int, seed: int) -> F32:
    """Hills with nodata holes (edges and corners too) and an exactly flat patch."""
    z = hills(ny, nx, seed).astype(np.float32)
    rng = np.random.default_rng(seed)
    z[rng.random((ny, nx)) < 0.02] = np.nan
    z[0, 0] = z[-1, 3] = z[5, -1] = np.nan
    z[8:12, 10:15] = np.float32(50.0)
    return z


def _same(a: npt.NDArray[np.generic], b: npt.NDArray[np.generic]) -> None:
    """Same dtype, shape and bits (−0.0 is not 0.0); NaN where NaN (its sign bit is noise)."""
    assert a.dtype == b.dtype and a.shape == b.shape
    if a.dtype == np.float32:
        nan = np.isnan(a)
        np.testing.assert_array_equal(nan, np.isnan(b), strict=True)
        a, b = a.view(np.uint32)[~nan], b.view(np.uint32)[~nan]
    np.testing.assert_array_equal(a, b, strict=True)


def _terrain(
    z: npt.NDArray[np.floating],
    dx: float | npt.NDArray[np.float64],
    dy: float | npt.NDArray[np.float64],
    halo: fused.Halo = fused.NO_HALO,
    threads: int | None = None,
) -> tuple[F32, F32]:
    ny, nx = z.shape[0] - halo.top - halo.bottom, z.shape[1] - halo.left - halo.right
    s, a = np.empty((ny, nx), np.float32), np.empty((ny, nx), np.float32)
    fused.terrain_into(z, dx, dy, s, a, halo, threads)
    return s, a


def _scenario(
    slope: F32, depth: float | F32, params: fused.ScenarioParams, threads: int | None = None
) -> fused.ScenarioArrays:
    out = fused.allocate_scenario((slope.shape[0], slope.shape[1]))
    fused.scenario_into(slope, depth, params, out, threads)
    return out


def _reference_terrain(
    z: F32, dx: float | npt.NDArray[np.float64], dy: float | npt.NDArray[np.float64]
) -> tuple[F32, F32]:
    gx, gy = kt.horn_gradient(z, dx, dy, "extrapolate")
    return kt.slope_from_gradient(gx, gy), kt.aspect_from_gradient(gx, gy)


@pytest.mark.parametrize(("ny", "nx", "seed"), [(37, 53, 1), (64, 29, 2), (2, 9, 3), (31, 2, 4)])
@pytest.mark.parametrize("threads", [1, 2])
def test_terrain__bit_identical_to_horn_kernels(ny: int, nx: int, seed: int, threads: int) -> None:
    big = ny > 20 and nx > 20
    z = _dem(ny, nx, seed) if big else hills(ny, nx, seed).astype(np.float32)
    ref_s, ref_a = _reference_terrain(z, 5.0, 5.0)
    s, a = _terrain(z, 5.0, 5.0, threads=threads)
    _same(s, ref_s)
    _same(a, ref_a)
    assert not big or np.isnan(a[9, 11])  # the flat patch: aspect nodata, as gdaldem


def test_terrain__geographic_rows_and_float64_input() -> None:
    """Per-row cell widths (a geographic grid) and a float64 DEM cast per strip."""
    z = _dem(45, 40, 7).astype(np.float64)
    dx = np.linspace(3.0, 4.5, 45)
    dy = np.full(45, 4.6)
    ref_s, ref_a = _reference_terrain(z.astype(np.float32), dx, dy)
    s, a = _terrain(z, dx, dy)
    _same(s, ref_s)
    _same(a, ref_a)


def _block_reference(z: F32, r0: int, r1: int, c0: int, c1: int) -> tuple[F32, F32]:
    """What ``fields.terrain`` computes on a dask block: horn_gradient_padded of its halo."""
    ny, nx = z.shape
    zp = np.pad(z, 1, constant_values=np.nan)[r0 : r1 + 2, c0 : c1 + 2].copy()
    top, bottom, left, right = r0 == 0, r1 == ny, c0 == 0, c1 == nx
    if top:
        zp[0] = 2.0 * zp[1] - zp[2]
    if bottom:
        zp[-1] = 2.0 * zp[-2] - zp[-3]
    if left:
        zp[:, 0] = 2.0 * zp[:, 1] - zp[:, 2]
    if right:
        zp[:, -1] = 2.0 * zp[:, -2] - zp[:, -3]
    dx = np.linspace(4.0, 5.0, ny)
    rows = np.clip(np.arange(r0 - 1, r1 + 1), 0, ny - 1)
    corners = (top and left, top and right, bottom and left, bottom and right)
    gx, gy = kt.horn_gradient_padded(
        zp, dx[rows].reshape(-1, 1), np.full((r1 - r0, 1), 5.0), corners
    )
    return kt.slope_from_gradient(gx, gy), kt.aspect_from_gradient(gx, gy)


@pytest.mark.parametrize(
    ("r0", "r1", "c0", "c1"), [(0, 20, 0, 16), (20, 41, 16, 33), (13, 41, 0, 33)]
)
def test_terrain__block_with_halo_as_dask_path(r0: int, r1: int, c0: int, c1: int) -> None:
    z = _dem(41, 33, 5)
    ny, nx = z.shape
    halo = fused.Halo(top=r0 > 0, bottom=r1 < ny, left=c0 > 0, right=c1 < nx)
    block = z[r0 - halo.top : r1 + halo.bottom, c0 - halo.left : c1 + halo.right]
    dx = np.linspace(4.0, 5.0, ny)[r0 - halo.top : r1 + halo.bottom]
    s, a = _terrain(block, dx, 5.0, halo)
    ref_s, ref_a = _block_reference(z, r0, r1, c0, c1)
    _same(s, ref_s)
    _same(a, ref_a)


def test_terrain_into__checks_output_shape() -> None:
    z = _dem(30, 30, 1)
    with pytest.raises(ValueError, match="float32 of shape"):
        fused.terrain_into(z, 5.0, 5.0, np.empty((30, 29), np.float32), np.empty((30, 30), "f4"))
    with pytest.raises(ValueError, match="2×2"):
        _terrain(z[:1], 5.0, 5.0)


def _depth(shape: tuple[int, int], kind: str) -> float | F32:
    if kind == "uniform":
        return 0.45
    rng = np.random.default_rng(3)
    d = rng.uniform(0.0, 0.9, shape).astype(np.float32)
    d[rng.random(shape) < 0.05] = np.nan
    return d


@pytest.mark.parametrize("depth_kind", ["uniform", "field"])
@pytest.mark.parametrize("tau_kind", ["uniform", "field"])
def test_scenario__bit_identical_to_scenario_arrays(depth_kind: str, tau_kind: str) -> None:
    z = _dem(48, 52, 11) * np.float32(6.0)  # steep enough for all four classes
    slope, _ = _terrain(z, 5.0, 5.0)
    depth = _depth(z.shape, depth_kind)
    tau_star: float | npt.NDArray[np.float64] = 480.0
    if tau_kind == "field":
        tau_star = np.random.default_rng(4).uniform(300.0, 700.0, z.shape)
        tau_star[3, 4] = np.nan
    cp = ConnectivityParams()
    sizes = CellSizes(np.full(48, 5.0), np.full(48, 5.0))
    depth_arr = np.broadcast_to(np.asarray(depth, np.float32), z.shape)
    ref = scenario_arrays(slope, np.ascontiguousarray(depth_arr), 300.0, tau_star, cp, sizes)

    params = fused.ScenarioParams(300.0, tau_star, cp.min_depth_m, cp.flat_slope_max_deg)
    out = _scenario(slope, depth, params, threads=2)
    trig = out.triggerable == 1
    connected = kconn.components_with_trigger(out.domain, trig, 8)
    remote, hazard = np.empty(z.shape, np.uint8), np.empty(z.shape, np.uint8)
    fused.classes_into(out, connected, remote, hazard, threads=2)

    layers: list[tuple[str, npt.NDArray[np.generic]]] = [
        ("snow_depth", out.snow_depth),
        ("slab_thickness", out.slab_thickness),
        ("shear_stress", out.shear_stress),
        ("stress_ratio", out.stress_ratio),
        ("triggerable", out.triggerable),
        ("remote_trigger", remote),
        ("hazard_class", hazard),
    ]
    for name, got in layers:
        _same(got, ref[name])
    expected = {1, 2, 3, 255} | ({0} if depth_kind == "field" else set())
    assert set(np.unique(hazard).tolist()) >= expected  # the case exercises every class


def test_scenario__flags_are_the_connectivity_kernels() -> None:
    z = _dem(40, 40, 12) * np.float32(6.0)
    slope, _ = _terrain(z, 5.0, 5.0)
    depth = _depth(z.shape, "field")
    out = _scenario(slope, depth, fused.ScenarioParams(300.0, 480.0, 0.05, 20.0))
    domain = kconn.collapse_domain(out.snow_depth, 0.05)
    trig = kconn.triggerable(domain, out.shear_stress, 480.0)
    _same(out.domain, domain)
    _same(out.triggerable == 1, trig)
    _same(out.flat, kconn.flat_collapse_zone(domain, trig, slope, 20.0))
    _same(out.triggerable == fused.NODATA_U8, np.isnan(out.snow_depth))


def test_terrain__north_facing_plane_keeps_negative_zero_aspect() -> None:
    """gx = +0 exactly, slope facing north: atan2(−0, +) = −0°, which the reference keeps."""
    z = np.repeat((np.arange(20, dtype=np.float32) * np.float32(3.0))[:, None], 12, axis=1)
    ref_s, ref_a = _reference_terrain(z, 5.0, 5.0)
    assert np.signbit(ref_a[5, 5]) and ref_a[5, 5] == 0.0
    s, a = _terrain(z, 5.0, 5.0)
    _same(s, ref_s)
    _same(a, ref_a)


def test_terrain__infinite_elevation_as_reference() -> None:
    """hypot(inf, nan) = inf: the strip falls back to np.hypot."""
    z = _dem(30, 30, 9)
    z[14, 14] = np.inf
    z[20, 3] = -np.inf
    with np.errstate(invalid="ignore"):
        ref_s, ref_a = _reference_terrain(z, 5.0, 5.0)
        s, a = _terrain(z, 5.0, 5.0)
    _same(s, ref_s)
    _same(a, ref_a)
    assert np.any(ref_s == 90.0)


def _same_classes(
    out: fused.ScenarioArrays,
    ref: npt.NDArray[np.bool_],
    comp: components.Components,
    hit: npt.NDArray[np.bool_],
) -> None:
    """classes_into by the labels and hits gives the flags and classes it gives by the
    reference connected mask."""
    by_mask = np.empty((2, *out.domain.shape), np.uint8)
    by_labels = np.empty((2, *out.domain.shape), np.uint8)
    fused.classes_into(out, ref, by_mask[0], by_mask[1])
    fused.classes_into(out, (comp.labels, hit), by_labels[0], by_labels[1])
    _same(by_labels, by_mask)


def test_label_components__as_components_with_trigger() -> None:
    z = _dem(50, 44, 13) * np.float32(6.0)
    slope, _ = _terrain(z, 5.0, 5.0)
    out = _scenario(slope, _depth(z.shape, "field"), fused.ScenarioParams(300.0, 480.0))
    comp, hit = components.label_components(out, 8)
    ref = kconn.components_with_trigger(out.domain, out.triggerable == 1, 8)
    _same(hit[comp.labels], ref)
    _same_classes(out, ref, comp, hit)


def test_label_components__reused_only_for_the_same_domain() -> None:
    """A second uniform scenario (same W) reuses the labels; another W is labelled anew."""
    z = _dem(40, 36, 14) * np.float32(6.0)
    slope, _ = _terrain(z, 5.0, 5.0)
    first = _scenario(slope, 0.45, fused.ScenarioParams(300.0, 480.0))
    comp, _ = components.label_components(first, 8)
    second = _scenario(slope, 0.8, fused.ScenarioParams(300.0, 480.0))
    again, hit = components.label_components(second, 8, previous=comp)
    assert again is comp
    _same(
        hit[comp.labels], kconn.components_with_trigger(second.domain, second.triggerable == 1, 8)
    )
    patchy = _scenario(slope, _depth(z.shape, "field"), fused.ScenarioParams(300.0, 480.0))
    fresh, hit = components.label_components(patchy, 8, previous=comp)
    assert fresh is not comp
    _same(
        hit[fresh.labels], kconn.components_with_trigger(patchy.domain, patchy.triggerable == 1, 8)
    )
    four, _ = components.label_components(second, 4, previous=comp)
    assert four is not comp


def test_hits_and_same_cells__in_threads_as_in_one() -> None:
    """Components.hits marks per thread and ORs; same_cells compares by strips: the answers
    of one thread and of numpy, on a grid of many strips (the fixture's small strips)."""
    rows = 60
    assert rows * 40 > 10 * fused.STRIP_CELLS
    z = _dem(rows, 40, 15) * np.float32(6.0)
    slope, _ = _terrain(z, 5.0, 5.0)
    out = _scenario(slope, _depth(z.shape, "field"), fused.ScenarioParams(300.0, 480.0))
    comp, hit = components.label_components(out, 8)
    assert comp.n >= 2
    ref = kconn.components_with_trigger(out.domain, out.triggerable == 1, 8)
    _same(hit[comp.labels], ref)
    _same(comp.hits(out, threads=2), comp.hits(out, threads=1))
    other = out.domain.copy()
    assert components.same_cells(out.domain, other, threads=2)
    for r in (0, rows // 2, rows - 1):
        other[r, 7] = not other[r, 7]
        assert not components.same_cells(out.domain, other, threads=2)
        other[r, 7] = not other[r, 7]
    assert not components.same_cells(out.domain, other[:-1])


def test_label_components__whole_grid_domain_is_one_component(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """W = every cell (a DEM without nodata): label 1 everywhere, as scipy's, filled by
    strips without scipy's pass; one False cell anywhere (last strip too) and scipy labels."""
    from scipy import ndimage

    z = hills(60, 40, 19).astype(np.float32) * np.float32(6.0)
    slope, _ = _terrain(z, 5.0, 5.0)
    out = _scenario(slope, 0.6, fused.ScenarioParams(300.0, 480.0))
    assert components.every_cell(out.domain, threads=2)
    ref, n_ref = ndimage.label(out.domain, structure=np.ones((3, 3), bool))
    calls: list[int] = []
    label = ndimage.label
    monkeypatch.setattr(ndimage, "label", lambda *a, **k: calls.append(1) or label(*a, **k))
    comp, hit = components.label_components(out, 8)
    assert comp.n == n_ref == 1 and not calls
    _same(comp.labels, ref.astype(np.int32))
    _same(hit[comp.labels], kconn.components_with_trigger(out.domain, out.triggerable == 1, 8))
    out.domain[-1, -1] = False
    assert not components.every_cell(out.domain, threads=2)
    comp, _ = components.label_components(out, 8)
    assert calls and comp.n == 1 and comp.labels[-1, -1] == 0


@pytest.mark.parametrize("tau_star", [1.0, 1e9])
def test_classes__all_or_no_component_hit_as_by_labels(tau_star: float) -> None:
    """Every component of W holds a T cell (τ* 1 Pa), or none does (τ* 1e9 Pa):
    classes_into looks up the W mask instead of the labels, with the same flags and classes
    as the reference connectivity kernel."""
    z = _dem(60, 40, 16) * np.float32(6.0)
    z[:, 20] = np.nan  # two halves at least
    slope, _ = _terrain(z, 5.0, 5.0)
    out = _scenario(slope, 0.6, fused.ScenarioParams(300.0, tau_star))
    comp, hit = components.label_components(out, 8)
    assert comp.n >= 2 and (hit[1:].all() if tau_star < 1e6 else not hit[1:].any())
    ref = kconn.components_with_trigger(out.domain, out.triggerable == 1, 8)
    _same_classes(out, ref, comp, hit)


def test_hits__stop_once_every_component_is_marked() -> None:
    """mark_hits returns at once when every label is already marked; Components.hits gives
    the reference answer with the early stop on many strips and two threads."""
    labels = np.ones((4, 5), np.int32)
    flags = np.ones((4, 5), np.uint8)
    hit = np.zeros(2, bool)
    assert fused.nb.mark_hits(labels, flags, hit, 1) == 1 and not hit.any()
    assert fused.nb.mark_hits(labels, flags, hit, 0) == 1 and hit[1]
    z = _dem(80, 40, 17) * np.float32(6.0)
    slope, _ = _terrain(z, 5.0, 5.0)
    out = _scenario(slope, 0.6, fused.ScenarioParams(300.0, 480.0))
    comp, hit = components.label_components(out, 8)
    ref = kconn.components_with_trigger(out.domain, out.triggerable == 1, 8)
    _same(hit[comp.labels], ref)
    _same(comp.hits(out, threads=2), hit)


def test_label_components__sloped_domains_reused_without_comparing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Two uniform depths above the minimum over one slope grid: W = the cells with a slope
    in both (domain_is_sloped), so the second reuses the first's components unseen."""
    z = _dem(40, 36, 18) * np.float32(6.0)
    slope, _ = _terrain(z, 5.0, 5.0)
    params = fused.ScenarioParams(300.0, 480.0)
    assert components.domain_is_sloped(0.45, params) and components.domain_is_sloped(0.05, params)
    assert not components.domain_is_sloped(0.04, params)
    assert not components.domain_is_sloped(float("nan"), params)
    assert not components.domain_is_sloped(_depth(z.shape, "field"), params)
    assert not components.domain_is_sloped(
        0.45, fused.ScenarioParams(300.0, np.full(z.shape, 480.0))
    )
    first = _scenario(slope, 0.45, params)
    _same(first.domain, np.isfinite(slope))
    comp, _ = components.label_components(first, 8, sloped=True)
    second = _scenario(slope, 0.8, params)
    _same(second.domain, first.domain)

    def never(*args: object, **kwargs: object) -> bool:
        raise AssertionError("the grids were compared")

    monkeypatch.setattr(components, "same_cells", never)
    again, hit = components.label_components(second, 8, previous=comp, sloped=True)
    assert again is comp
    ref = kconn.components_with_trigger(second.domain, second.triggerable == 1, 8)
    _same(hit[comp.labels], ref)
    with pytest.raises(AssertionError, match="compared"):
        components.label_components(second, 8, previous=comp)  # not known: compared


@pytest.mark.parametrize("n_scenarios", [1, 3])
def test_map_hazard__fused_path_gives_the_fields_numbers(
    monkeypatch: pytest.MonkeyPatch, n_scenarios: int
) -> None:
    """map_hazard in memory (fused kernels, stacked outputs, shared labels) against the fields
    path (``fields.terrain`` + ``fields.hazard.scenario_dataset`` + ``xr.concat``)."""
    from hazardmap.mapping import core as mapping
    from hazardmap.synthetic import synthetic_dem

    dem = synthetic_dem("valley", shape=(90, 70), slope_deg=35.0)
    dem = dem + (3.0 * np.sin(np.arange(70) / 4.0)).astype(np.float32)
    dem[40:43, 10:14] = np.nan
    patchy = dem.copy(data=_depth(dem.shape, "field"))
    depths = dict(list({"a": 0.45, "b": 0.8, "c": patchy}.items())[:n_scenarios])
    fused_ds = mapping.map_hazard(dem, depths)
    monkeypatch.setattr(mapping, "_fusable", lambda *args: False)
    ref = mapping.map_hazard(dem, depths)
    assert list(fused_ds.data_vars) == list(ref.data_vars)
    for name in ref.data_vars:
        _same(np.asarray(fused_ds[name].values), np.asarray(ref[name].values))
    fused_ds.attrs.pop("history", None)
    ref.attrs.pop("history", None)
    xr.testing.assert_identical(fused_ds, ref)  # dims, coordinates, attributes too
