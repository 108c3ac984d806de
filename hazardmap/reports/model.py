"""Text report and figures of the weak-layer model (for ``hazardmap model``).

Reproduces the paper's numbers from the kernels (Louchet, §2.1 Fig. 1 and §3.3 Fig. 3):
the fold Σ*, N_C* of eq. (10) beside the printed 7.04 / ≈ 0.07, the critical stress τ*
(given, or from the kinetics η0, A, B of eq. 11, optionally moved to another temperature
with eq. 5), the slope window of a vertical slab depth and the critical depth at a slope.

Figures use ``matplotlib.figure.Figure`` with the Agg canvas directly: no pyplot, no global
backend switch, imported only when a figure is drawn.

The ``model`` subcommand's options and printing are in :mod:`hazardmap.cli.model`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hazardmap.constants import PAPER_DENSITY_KG_M3, PAPER_TAU_STAR_PA
from hazardmap.fields import critical_stress as fcs
from hazardmap.io.atomic import atomic_file, check_file_target
from hazardmap.kernels import fold, slab, slurry, stress
from hazardmap.workflow import Kinetics, TemperatureSpec, WeakLayerSpec

if TYPE_CHECKING:
    from matplotlib.figure import Figure

logger = logging.getLogger(__name__)

#: Paper's calibration of τ* (§3.3: ρ = 300 kg/m³, 30 cm slab at 33° → τ* ≈ 480 Pa).
DEFAULT_TAU_STAR_PA = PAPER_TAU_STAR_PA
#: Paper's slab density (§3.3, Fig. 3).
DEFAULT_DENSITY_KG_M3 = PAPER_DENSITY_KG_M3
#: Σ values of the three curves of Fig. 1 (top and bottom; the middle one is Σ*).
FIG1_SIGMA_LOW = 1.0
FIG1_SIGMA_HIGH = 15.0
#: Vertical slab depths of Fig. 3 (m) and their markers (triangles, crosses, stars, disks).
FIG3_DEPTHS_M = (0.10, 0.20, 0.30, 0.40)
FIG3_MARKERS = ("^", "x", "*", "o")

FIG1_NAME = "fig1_psi.png"
FIG3_NAME = "fig3_stress.png"


@dataclass(frozen=True)
class ModelSettings:
    """Resolved inputs of the model report.

    Attributes:
        tau_star_pa: τ* given directly (Pa), used when ``kinetics`` is None.
        kinetics: η0, A, B to compute τ* from (eq. 11 at Σ*), or None.
        temperature: shift τ* from T_ref to T (eq. 5), or None.
        density_kg_m3: slab density ρ (kg/m³).
        depth_m: vertical depth whose slope window is reported (m), or None.
        slope_deg: slope whose critical vertical depth is reported (degrees), or None.
    """

    tau_star_pa: float = DEFAULT_TAU_STAR_PA
    kinetics: Kinetics | None = None
    temperature: TemperatureSpec | None = None
    density_kg_m3: float = DEFAULT_DENSITY_KG_M3
    depth_m: float | None = None
    slope_deg: float | None = None


def _weak_layer(settings: ModelSettings) -> WeakLayerSpec:
    return WeakLayerSpec(settings.tau_star_pa, settings.kinetics, settings.temperature)


def reference_critical_stress(settings: ModelSettings) -> float:
    """τ* at the reference temperature (Pa): given, or η0 √(B Σ*/(4A)) (§3.3, eq. 11)."""
    return fcs.reference_critical_stress(_weak_layer(settings))


def effective_critical_stress(settings: ModelSettings) -> float:
    """τ* at the target temperature if one is given, else at the reference (Pa), eq. (5)."""
    return fcs.uniform_critical_stress(_weak_layer(settings))


def _fold_lines() -> list[str]:
    star = fold.sigma_star()
    rel = star.sigma_star / fold.PAPER_SIGMA_STAR - 1.0
    n_a, n_r = fold.fixed_points(FIG1_SIGMA_HIGH)
    sigma_np = float(fold.fixed_point_sigma(slurry.N_P))
    return [
        "Fold of eq. 10 (psi = 0 and dpsi/dN_C = 0), solved numerically:",
        f"  Sigma* = {star.sigma_star:.6f}    paper: {fold.PAPER_SIGMA_STAR}"
        f"  (computed differs by {100.0 * rel:+.2f} %)",
        f"  N_C*   = {star.nc_star:.6f}    paper: ~{fold.PAPER_NC_STAR}",
        f"  at Sigma = {FIG1_SIGMA_HIGH:g}: attractor N_A = {float(n_a):.5f},"
        f" repulsor N_R = {float(n_r):.5f}",
        f"  N_R reaches the validity limit N_p = {slurry.N_P} at Sigma = {sigma_np:.3f}",
    ]


def _stress_lines(settings: ModelSettings) -> list[str]:
    tau_ref = reference_critical_stress(settings)
    k = settings.kinetics
    if k is None:
        lines = [f"Critical shear stress: tau* = {tau_ref:.1f} Pa (given)"]
    else:
        lines = [
            f"Critical shear stress: tau* = eta0 sqrt(B Sigma*/(4A)) = {tau_ref:.4g} Pa",
            f"  (eta0 = {k.eta0_pa_s:g} Pa s, A = {k.a:g}, B = {k.b_per_s2:g} 1/s^2)",
        ]
    t = settings.temperature
    if t is not None:
        lines.append(
            f"  at T = {t.t_k:g} K (Q = {t.q_ev:g} eV, T_ref = {t.t_ref_k:g} K):"
            f" tau*(T) = {effective_critical_stress(settings):.4g} Pa"
        )
    return lines


def _slab_lines(settings: ModelSettings) -> list[str]:
    tau = effective_critical_stress(settings)
    rho = settings.density_kg_m3
    h45 = float(slab.critical_depth(45.0, tau, rho))
    lines = [
        f"Slab on an infinite slope (rho = {rho:g} kg/m^3, g = {slab.G_M_S2} m/s^2,"
        " vertical depth, eq. 13):",
        f"  smallest vertical depth that can release (at 45 deg): {h45:.4f} m",
    ]
    if settings.depth_m is not None:
        lo, hi = (float(v) for v in slab.slope_window(settings.depth_m, tau, rho))
        if np.isnan(lo):
            lines.append(f"  depth {settings.depth_m:g} m: no slope reaches tau* (empty window)")
        else:
            lines.append(
                f"  depth {settings.depth_m:g} m: release possible for slopes"
                f" {lo:.2f} - {hi:.2f} deg (integer degrees {int(np.ceil(lo))}"
                f" - {int(np.floor(hi))})"
            )
    if settings.slope_deg is not None:
        hc = float(slab.critical_depth(settings.slope_deg, tau, rho))
        lines.append(f"  slope {settings.slope_deg:g} deg: critical vertical depth {hc:.4f} m")
    if settings.depth_m is None and settings.slope_deg is None:
        lines.append(
            "  (give --depth-m D for the slope window of a depth, --slope-deg A for the "
            "critical depth of a slope)"
        )
    return lines


def model_report(settings: ModelSettings) -> str:
    """Plain-text report of the model's numbers (fold, τ*, slope window, critical depth)."""
    lines = ["hazardmap model: weak-layer fluid-solid transition (Louchet)", ""]
    lines += [*_fold_lines(), "", *_stress_lines(settings), "", *_slab_lines(settings)]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------


def _new_figure() -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 5.2), dpi=130, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path, overwrite: bool) -> None:
    """Write a figure as PNG atomically (:func:`hazardmap.io.atomic.atomic_file`)."""
    from hazardmap.io.quicklook import save_png

    with atomic_file(path, overwrite=overwrite) as tmp:
        save_png(fig, tmp)


def figure_psi() -> Figure:
    """Fig. 1: ψ(N_C) of eq. (10) for Σ = 1, Σ*, 15 with fixed points A, R and the fold."""
    star = fold.sigma_star()
    n = np.linspace(1e-5, slurry.N_P, 600)
    fig = _new_figure()
    ax = fig.add_subplot()
    curves = [
        (FIG1_SIGMA_LOW, rf"$\Sigma = {FIG1_SIGMA_LOW:g}$ (low stress: clots)", "tab:blue"),
        (star.sigma_star, rf"$\Sigma = \Sigma^* = {star.sigma_star:.3f}$ (fold)", "tab:gray"),
        (FIG1_SIGMA_HIGH, rf"$\Sigma = {FIG1_SIGMA_HIGH:g}$ (high stress)", "tab:red"),
    ]
    for s, label, colour in curves:
        ax.plot(n, slurry.psi(n, s), color=colour, lw=2.0, label=label)
    ax.axhline(0.0, color="black", lw=0.8)
    n_a, n_r = (float(v) for v in fold.fixed_points(FIG1_SIGMA_HIGH))
    arrow = {"arrowstyle": "->", "color": "black"}
    ax.plot([n_a, n_r], [0.0, 0.0], "o", color="tab:red", ms=7, zorder=5)
    ax.annotate(
        f"A (attractor)\n$N_A$ = {n_a:.4f}",
        (n_a, 0.0),
        xytext=(0.004, -1.5),
        fontsize=11,
        va="bottom",
        arrowprops=arrow,
    )
    ax.annotate(
        f"R (repulsor)\n$N_R$ = {n_r:.4f}",
        (n_r, 0.0),
        xytext=(0.235, -1.5),
        fontsize=11,
        va="bottom",
        arrowprops=arrow,
    )
    ax.plot([star.nc_star], [0.0], "D", color="tab:gray", ms=7, zorder=5)
    ax.annotate(
        f"fold: $N_C^*$ = {star.nc_star:.4f}, $\\Sigma^*$ = {star.sigma_star:.3f}\n"
        "(paper: 7.04 and ≈ 0.07)",
        (star.nc_star, 0.0),
        xytext=(0.075, -0.62),
        fontsize=10.5,
        arrowprops=arrow,
    )
    ax.set_xlim(0.0, slurry.N_P)
    ax.set_ylim(-1.6, None)
    ax.set_xlabel(r"cluster concentration $N_C$", fontsize=12)
    ax.set_ylabel(r"$\psi(N_C)$  (sign of $dN_C/dt$)", fontsize=12)
    ax.set_title(r"Eq. 10: $\psi(N_C)$ parametrised by $\Sigma$ (paper Fig. 1)", fontsize=13)
    ax.tick_params(labelsize=11)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=10.5, loc="upper left")
    return fig


def figure_stress(tau_star_pa: float, density_kg_m3: float) -> Figure:
    """Fig. 3: eq. (13) τ vs slope for vertical depths 10–40 cm, with the τ* line."""
    alpha = np.linspace(0.0, 90.0, 181)
    fig = _new_figure()
    ax = fig.add_subplot()
    for depth, marker in zip(FIG3_DEPTHS_M, FIG3_MARKERS, strict=True):
        ax.plot(
            alpha,
            stress.shear_stress(depth, alpha, density_kg_m3),
            marker=marker,
            markevery=6,
            ms=8,
            lw=1.6,
            label=rf"$h_\parallel$ = {100 * depth:.0f} cm",
        )
    ax.axhline(tau_star_pa, color="black", ls="--", lw=1.6, label=f"τ* = {tau_star_pa:.0f} Pa")
    top = max(tau_star_pa, float(stress.shear_stress(FIG3_DEPTHS_M[-1], 45.0, density_kg_m3)))
    deepest = FIG3_DEPTHS_M[-1]
    lo, hi = (float(v) for v in slab.slope_window(deepest, tau_star_pa, density_kg_m3))
    if not np.isnan(lo):
        ax.axvspan(lo, hi, color="tab:orange", alpha=0.12, lw=0)
        ax.text(
            45.0,
            0.06 * top,
            f"{100 * deepest:.0f} cm releases on {lo:.1f}°–{hi:.1f}°",
            ha="center",
            fontsize=11,
            color="saddlebrown",
        )
    ax.set_xlim(0.0, 90.0)
    ax.set_ylim(0.0, 1.32 * top)
    ax.set_xticks(np.arange(0, 91, 10))
    ax.set_xlabel("slope angle α (degrees)", fontsize=12)
    ax.set_ylabel("weak-layer shear stress τ (Pa)", fontsize=12)
    ax.set_title(
        f"Eq. 13: τ = ρ g h∥ sin2α / 2, ρ = {density_kg_m3:g} kg/m³ (paper Fig. 3)", fontsize=13
    )
    ax.tick_params(labelsize=11)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=10.5, loc="upper center", ncols=3)
    return fig


def write_figures(
    directory: Path, tau_star_pa: float, density_kg_m3: float, overwrite: bool = False
) -> list[Path]:
    """Write ``fig1_psi.png`` and ``fig3_stress.png`` into ``directory`` (created if needed).

    Raises:
        OutputError: a target exists and ``overwrite`` is False, or cannot be written;
            every target is checked before the first is written, so nothing is written.
    """
    targets = [directory / FIG1_NAME, directory / FIG3_NAME]
    for target in targets:
        check_file_target(target, overwrite)
    _save(figure_psi(), targets[0], overwrite)
    _save(figure_stress(tau_star_pa, density_kg_m3), targets[1], overwrite)
    return targets
