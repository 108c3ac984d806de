"""Parallel chunk encoding writes the same NetCDF-4 file contents as netCDF4 itself."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import h5py
import netCDF4
import numpy as np
import numpy.typing as npt
import pytest

from hazardmap.io.hdf5_chunks import compressor, is_direct_writable, shuffle, write_block

SHAPE = (2, 70, 45)  # not a multiple of the chunks: edge chunks are padded
CHUNKS = (1, 32, 16)


def _arrays() -> dict[str, npt.NDArray[np.generic]]:
    rng = np.random.default_rng(7)
    f = rng.normal(1500, 300, SHAPE).astype(np.float32)
    f[0, :3, :5] = -9999.0  # a nodata patch
    flags = rng.integers(0, 4, SHAPE).astype(np.uint8)
    flags[1, -1, -1] = 255
    return {"elevation": f, "hazard_class": flags, "distance": f.astype(np.float64) * 1.5}


def _create(path: Path, arrays: dict[str, npt.NDArray[np.generic]], fill: bool) -> None:
    with netCDF4.Dataset(path, "w") as ds:
        for dim, n in zip(("scenario", "y", "x"), SHAPE, strict=True):
            ds.createDimension(dim, n)
        for name, values in arrays.items():
            var = ds.createVariable(
                name,
                values.dtype,
                ("scenario", "y", "x"),
                zlib=True,
                complevel=1,
                shuffle=True,
                chunksizes=CHUNKS,
            )
            var.units = "m"
            if fill:
                var[:] = values


def test_shuffle_is_hdf5_byte_transpose() -> None:
    a = np.array([0x01020304, 0x05060708], dtype="<u4")
    assert shuffle(a).tobytes() == bytes([4, 8, 3, 7, 2, 6, 1, 5])


@pytest.mark.parametrize("dtype", ["u1", "<i2", "<f4", ">f4", "<f8", "<c16"])
def test_shuffle__compiled_transpose_as_numpy(dtype: str) -> None:
    """The compiled loops (2, 4, 8 bytes) and numpy's (others) give numpy's byte transpose
    of a non-contiguous block."""
    rng = np.random.default_rng(5)
    block = rng.integers(0, 2**31, (37, 29)).astype(dtype)[::2, 1:]
    size = block.dtype.itemsize
    flat = np.ascontiguousarray(block).view(np.uint8)
    expected = flat.reshape(-1, size).T.tobytes()
    got = shuffle(block)
    assert got.dtype == np.uint8 and got.tobytes() == expected


@pytest.mark.parametrize("use_isal", [True, False])
def test_direct_chunks_read_back_identical(tmp_path: Path, use_isal: bool) -> None:
    arrays = _arrays()
    ref, fast = tmp_path / "ref.nc", tmp_path / "fast.nc"
    _create(ref, arrays, fill=True)
    _create(fast, arrays, fill=False)
    with h5py.File(fast, "r+") as f:
        for name, values in arrays.items():
            dset = f[name]
            assert is_direct_writable(dset)
            if use_isal:
                write_block(dset, values, threads=2)
            else:
                write_block(dset, values[:, :64, :], threads=2)  # aligned partial block
                write_block(dset, values[:, 64:, :], (0, 64, 0))
    assert compressor(True)(b"x" * 100, 1) != b""
    with netCDF4.Dataset(ref) as a, netCDF4.Dataset(fast) as b:
        for name, values in arrays.items():
            assert a[name].filters() == b[name].filters()
            assert a[name].chunking() == b[name].chunking()
            got = np.asarray(b[name][:].data)
            assert got.dtype == values.dtype
            assert np.array_equal(got.view(np.uint8), values.view(np.uint8))  # bit-identical
            assert np.array_equal(np.asarray(a[name][:].data), got)


def test_misaligned_block_refused(tmp_path: Path) -> None:
    arrays = _arrays()
    path = tmp_path / "x.nc"
    _create(path, arrays, fill=False)
    with h5py.File(path, "r+") as f, pytest.raises(ValueError, match="not aligned"):
        write_block(f["elevation"], arrays["elevation"][:, :10, :], (0, 5, 0))


@pytest.mark.skipif(shutil.which("gdalinfo") is None, reason="gdalinfo not installed")
def test_gdal_reads_direct_chunks(tmp_path: Path) -> None:
    arrays = _arrays()
    path = tmp_path / "fast.nc"
    _create(path, arrays, fill=False)
    with h5py.File(path, "r+") as f:
        write_block(f["elevation"], arrays["elevation"])
    out = subprocess.run(
        ["gdalinfo", "-stats", f'NETCDF:"{path}":elevation'],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    valid = arrays["elevation"][0][arrays["elevation"][0] != -9999.0]
    assert f"Maximum={valid.max():.3f}" in out
