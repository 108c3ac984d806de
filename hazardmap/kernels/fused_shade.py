"""The map hillshade by the fused gradient (issue 13): ``kernels.terrain.hillshade``'s values
from :mod:`hazardmap.kernels.fused`'s Horn gradient, strip by strip, without its float64
gradient temporaries (a third of a streamed 8192² run's hillshade cost was the gradient).

Bit-identical to ``terrain.hillshade`` (tests): the fused kernel gives exactly −gx and −gy,
and the shade is evaluated with the same operations and types — ``(sin φ − gx sin θ cos φ −
gy cos θ cos φ) / √(1 + gx² + gy²)`` in float64 over a float32 norm, clipped to [0, 1] —
written with −gx, −gy: ``a − b`` is ``a + (−b)`` and ``x²`` is ``(−x)²`` bit for bit.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hazardmap.kernels.fused import (
    NO_HALO,
    Halo,
    Spacing,
    _block,
    _neg_gradient_strip,
    run_strips,
    thread_scratch,
)


def hillshade_into(
    z: npt.NDArray[np.floating],
    dx_m: Spacing,
    dy_m: Spacing,
    out: npt.NDArray[np.float32],
    halo: Halo = NO_HALO,
    azimuth_deg: float = 315.0,
    altitude_deg: float = 45.0,
    threads: int | None = None,
) -> None:
    """Lambertian hillshade in [0, 1] (float32, NaN where the gradient is) of a block into
    ``out``; arguments as :func:`hazardmap.kernels.fused.terrain_into`, sun as
    ``terrain.hillshade`` (azimuth θ clockwise from north, altitude φ, degrees)."""
    b = _block(z, dx_m, dy_m, halo)
    if out.shape != (b.ny, b.nx) or out.dtype != np.float32:
        raise ValueError(f"out must be float32 of shape {(b.ny, b.nx)}, got {out.shape}")
    alt, az = np.radians(altitude_deg), np.radians(azimuth_deg)  # float64 scalars
    sin_alt, cos_alt, sin_az, cos_az = np.sin(alt), np.cos(alt), np.sin(az), np.cos(az)

    def strip(r0: int, r1: int) -> None:
        ngx, ngy = _neg_gradient_strip(b, r0, r1)
        norm = thread_scratch("norm", ngx.shape, np.float32)
        sq = thread_scratch("sq", ngx.shape, np.float32)
        np.multiply(ngx, ngx, out=norm)
        np.add(norm, np.float32(1.0), out=norm)  # 1.0 + gx·gx (float32, as the reference)
        np.multiply(ngy, ngy, out=sq)
        np.add(norm, sq, out=norm)
        np.sqrt(norm, out=norm)
        shade = thread_scratch("shade", ngx.shape, np.float64)
        term = thread_scratch("term", ngx.shape, np.float64)
        np.multiply(ngx, sin_az, out=shade)  # −gx sin θ (float64)
        np.multiply(shade, cos_alt, out=shade)
        np.add(sin_alt, shade, out=shade)  # sin φ − gx sin θ cos φ
        np.multiply(ngy, cos_az, out=term)
        np.multiply(term, cos_alt, out=term)
        np.add(shade, term, out=shade)  # … − gy cos θ cos φ
        np.divide(shade, norm, out=shade)
        np.clip(shade, 0.0, 1.0, out=shade)
        np.copyto(out[r0:r1], shade, casting="same_kind")

    run_strips(strip, b.ny, b.nx, threads)
