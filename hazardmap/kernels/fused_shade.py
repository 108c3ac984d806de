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

from hazardmap.kernels import fused_nb as nb
from hazardmap.kernels.fused import (
    NO_HALO,
    Halo,
    Spacing,
    _block,
    _neg_gradient_strip,
    run_strips,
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

    sun = (float(sin_alt), float(cos_alt), float(sin_az), float(cos_az))

    def strip(r0: int, r1: int) -> None:
        ngx, ngy = _neg_gradient_strip(b, r0, r1)
        nb.shade_cells(ngx, ngy, sun, out[r0:r1])  # one compiled pass (session 9)

    run_strips(strip, b.ny, b.nx, threads)
