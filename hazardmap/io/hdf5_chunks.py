"""Parallel chunk encoding for NetCDF-4 variables: standard shuffle + deflate, many threads.

HDF5 runs its filters (shuffle, deflate) in the writing thread, one chunk after another, so
a NetCDF-4 write is bound by one core's zlib. Here the file's structure (dimensions,
variables, attributes, chunking, filters) is created by netCDF4 as before; then each chunk
of a variable is shuffled (HDF5's byte transpose) and deflated in a thread pool — by ISA-L
(``isal.isal_zlib``, several times faster than zlib at level 1) —
and stored as is with h5py's ``write_direct_chunk``. The stored chunks are ordinary
shuffle + deflate chunks: netCDF4, xarray, GDAL and QGIS read them like any other, and the
values are bit-identical to the netCDF4 writer's (checked in tests/io/test_hdf5_chunks.py).

Measured on one 8192² float32 layer (2 cores, loaded machine): netCDF4 zlib level 1 +
shuffle 5.7 s; this module with ISA-L 1.2 s, file 3.6 % larger (ISA-L's level 1 finds
slightly shorter matches).
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from itertools import product
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import numpy.typing as npt
from isal import isal_zlib
from numba import njit

Compressor = Callable[[Any, int], bytes]

#: ISA-L's highest level (its levels are 0–3; zlib's 1–9).
ISAL_MAX_LEVEL = 3


def compressor(use_isal: bool = True) -> Compressor:
    """Deflate in the zlib stream format that HDF5's deflate filter reads: ISA-L or zlib."""
    if use_isal:
        return lambda data, level: bytes(isal_zlib.compress(data, min(level, ISAL_MAX_LEVEL)))
    return zlib.compress


def shuffle(block: npt.NDArray[np.generic]) -> npt.NDArray[np.uint8]:
    """HDF5's shuffle filter: byte k of every element together, for k = 0 .. itemsize-1.

    Elements of 2, 4 or 8 bytes are transposed by a compiled loop (issue 13, session 9: a
    1 MB float32 chunk 0.06 ms instead of numpy's strided copy, 0.4 ms), others by numpy."""
    size = block.dtype.itemsize
    flat = np.ascontiguousarray(block).reshape(-1).view(np.uint8)
    if size == 1:
        return flat
    if size not in (2, 4, 8):
        return np.ascontiguousarray(flat.reshape(-1, size).T).reshape(-1)
    out = np.empty(flat.size, np.uint8)
    _shuffle_into(flat, size, out)
    return out


@njit(nogil=True, cache=True)
def _shuffle_into(src: npt.NDArray[np.uint8], size: int, out: npt.NDArray[np.uint8]) -> None:
    """``out[k·n + i] = src[size·i + k]`` (n elements of ``size`` bytes: 2, 4 or 8)."""
    n = src.size // size
    if size == 4:
        for i in range(n):
            j = 4 * i
            out[i], out[n + i], out[2 * n + i], out[3 * n + i] = (
                src[j],
                src[j + 1],
                src[j + 2],
                src[j + 3],
            )
    elif size == 2:
        for i in range(n):
            out[i], out[n + i] = src[2 * i], src[2 * i + 1]
    else:
        for i in range(n):
            for k in range(8):  # a constant trip count: unrolled
                out[k * n + i] = src[8 * i + k]


def is_direct_writable(dset: h5py.Dataset) -> bool:
    """True for a chunked dataset whose only filters are shuffle then deflate."""
    if dset.chunks is None or dset.compression != "gzip" or not dset.shuffle:
        return False
    plist = dset.id.get_create_plist()
    filters = [plist.get_filter(i)[0] for i in range(plist.get_nfilters())]
    return filters == [h5py.h5z.FILTER_SHUFFLE, h5py.h5z.FILTER_DEFLATE]


def _chunk_origins(
    shape: tuple[int, ...], offset: tuple[int, ...], chunks: tuple[int, ...]
) -> Iterator[tuple[int, ...]]:
    ranges = [range(0, n, c) for n, c in zip(shape, chunks, strict=True)]
    for local in product(*ranges):
        yield tuple(o + i for o, i in zip(offset, local, strict=True))


def _encode(
    values: npt.NDArray[np.generic],
    origin: tuple[int, ...],
    offset: tuple[int, ...],
    chunks: tuple[int, ...],
    level: int,
    compress: Compressor,
) -> bytes:
    local = tuple(slice(o - b, o - b + c) for o, b, c in zip(origin, offset, chunks, strict=True))
    part = values[local]
    if part.shape != chunks:  # an edge chunk is stored at full size (HDF5 ignores the pad)
        full = np.zeros(chunks, dtype=values.dtype)
        full[tuple(slice(0, n) for n in part.shape)] = part
        part = full
    return compress(shuffle(part), level)


def write_block(
    dset: h5py.Dataset,
    values: npt.NDArray[np.generic],
    offset: tuple[int, ...] | None = None,
    *,
    level: int = 1,
    threads: int | None = None,
) -> None:
    """Store ``values`` at ``offset`` of ``dset``, each chunk encoded in a thread pool.

    Args:
        dset: a dataset created (e.g. by netCDF4) with chunking and shuffle + deflate.
        values: the stored (encoded) values, in any dtype castable to the dataset's.
        offset: index of ``values[0, 0, ...]`` in the dataset; must lie on the chunk grid,
            and the block must end on it or at the dataset's edge. Default: the origin.
        level: deflate level (1: fastest).
        threads: encoding threads (default: one per core).

    Falls back to an ordinary h5py write when the dataset has other filters.
    """
    offset = offset or (0,) * values.ndim
    region = tuple(slice(o, o + n) for o, n in zip(offset, values.shape, strict=True))
    if not is_direct_writable(dset):
        dset[region] = values
        return
    chunks = tuple(int(c) for c in dset.chunks)
    _check_alignment(dset.shape, values.shape, offset, chunks)
    stored = np.ascontiguousarray(values, dtype=dset.dtype)
    compress = compressor()
    origins = list(_chunk_origins(stored.shape, offset, chunks))

    def encode(origin: tuple[int, ...]) -> bytes:
        return _encode(stored, origin, offset, chunks, level, compress)

    with ThreadPoolExecutor(max_workers=threads or os.cpu_count() or 1) as pool:
        for origin, data in zip(origins, pool.map(encode, origins), strict=True):
            dset.id.write_direct_chunk(origin, data, 0)


def _check_alignment(
    dshape: tuple[int, ...],
    bshape: tuple[int, ...],
    offset: tuple[int, ...],
    chunks: tuple[int, ...],
) -> None:
    for n, b, o, c in zip(dshape, bshape, offset, chunks, strict=True):
        if o % c or (o + b != n and (o + b) % c) or o + b > n:
            raise ValueError(
                f"block of shape {bshape} at {offset} is not aligned to chunks {chunks} of a "
                f"dataset of shape {dshape}"
            )


def write_variables(
    path: Path,
    arrays: dict[str, npt.NDArray[np.generic]],
    *,
    level: int = 1,
    threads: int | None = None,
) -> None:
    """Fill whole variables of a NetCDF-4 file that netCDF4 created (and closed)."""
    with h5py.File(path, "r+") as f:
        for name, values in arrays.items():
            dset = f[name]
            if not isinstance(dset, h5py.Dataset):
                raise TypeError(f"{path}: {name} is not a variable")
            write_block(dset, values, level=level, threads=threads)
