"""Text report and figures of the weak-layer model, and the ``hazardmap model`` subcommand.

Reproduces the paper's numbers from the kernels (Louchet, §2.1 Fig. 1 and §3.3 Fig. 3):
the fold Σ*, N_C* of eq. (10) beside the printed 7.04 / ≈ 0.07, the critical stress τ*
(given, or from the kinetics η0, A, B of eq. 11, optionally moved to another temperature
with eq. 5), the slope window of a vertical slab depth and the critical depth at a slope.

Figures use ``matplotlib.figure.Figure`` with the Agg canvas directly: no pyplot, no global
backend switch, imported only when a figure is drawn.

CLI hook: the top-level parser calls :func:`add_model_parser` on its subparsers; the
subcommand sets ``func=run_model`` so the dispatcher can call ``args.func(args)``.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hazardmap import pipeline
from hazardmap.kernels import slab, stress, weak_layer
from hazardmap.workflow import Kinetics, TemperatureSpec, WeakLayerSpec

if TYPE_CHECKING:
    from matplotlib.figure import Figure

logger = logging.getLogger(__name__)

#: Paper's calibration of τ* (§3.3: ρ = 300 kg/m³, 30 cm slab at 33° → τ* ≈ 480 Pa).
DEFAULT_TAU_STAR_PA = 480.0
#: Paper's slab density (§3.3, Fig. 3).
DEFAULT_DENSITY_KG_M3 = 300.0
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
    return pipeline.reference_critical_stress(_weak_layer(settings))


def effective_critical_stress(settings: ModelSettings) -> float:
    """τ* at the target temperature if one is given, else at the reference (Pa), eq. (5)."""
    return pipeline.uniform_critical_stress(_weak_layer(settings))


def _fold_lines() -> list[str]:
    fold = weak_layer.sigma_star()
    rel = fold.sigma_star / weak_layer.PAPER_SIGMA_STAR - 1.0
    n_a, n_r = weak_layer.fixed_points(FIG1_SIGMA_HIGH)
    sigma_np = float(weak_layer.fixed_point_sigma(weak_layer.N_P))
    return [
        "Fold of eq. 10 (psi = 0 and dpsi/dN_C = 0), solved numerically:",
        f"  Sigma* = {fold.sigma_star:.6f}    paper: {weak_layer.PAPER_SIGMA_STAR}"
        f"  (computed differs by {100.0 * rel:+.2f} %)",
        f"  N_C*   = {fold.nc_star:.6f}    paper: ~{weak_layer.PAPER_NC_STAR}",
        f"  at Sigma = {FIG1_SIGMA_HIGH:g}: attractor N_A = {float(n_a):.5f},"
        f" repulsor N_R = {float(n_r):.5f}",
        f"  N_R reaches the validity limit N_p = {weak_layer.N_P} at Sigma = {sigma_np:.3f}",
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


def _save_atomic(fig: Figure, path: Path) -> None:
    """Write a figure to a temporary file beside ``path`` and rename it into place."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def figure_psi() -> Figure:
    """Fig. 1: ψ(N_C) of eq. (10) for Σ = 1, Σ*, 15 with fixed points A, R and the fold."""
    fold = weak_layer.sigma_star()
    n = np.linspace(1e-5, weak_layer.N_P, 600)
    fig = _new_figure()
    ax = fig.add_subplot()
    curves = [
        (FIG1_SIGMA_LOW, rf"$\Sigma = {FIG1_SIGMA_LOW:g}$ (low stress: clots)", "tab:blue"),
        (fold.sigma_star, rf"$\Sigma = \Sigma^* = {fold.sigma_star:.3f}$ (fold)", "tab:gray"),
        (FIG1_SIGMA_HIGH, rf"$\Sigma = {FIG1_SIGMA_HIGH:g}$ (high stress)", "tab:red"),
    ]
    for s, label, colour in curves:
        ax.plot(n, weak_layer.psi(n, s), color=colour, lw=2.0, label=label)
    ax.axhline(0.0, color="black", lw=0.8)
    n_a, n_r = (float(v) for v in weak_layer.fixed_points(FIG1_SIGMA_HIGH))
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
    ax.plot([fold.nc_star], [0.0], "D", color="tab:gray", ms=7, zorder=5)
    ax.annotate(
        f"fold: $N_C^*$ = {fold.nc_star:.4f}, $\\Sigma^*$ = {fold.sigma_star:.3f}\n"
        "(paper: 7.04 and ≈ 0.07)",
        (fold.nc_star, 0.0),
        xytext=(0.075, -0.62),
        fontsize=10.5,
        arrowprops=arrow,
    )
    ax.set_xlim(0.0, weak_layer.N_P)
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
        FileExistsError: a target exists and ``overwrite`` is False (nothing is written).
    """
    targets = [directory / FIG1_NAME, directory / FIG3_NAME]
    existing = [str(p) for p in targets if p.exists()]
    if existing and not overwrite:
        raise FileExistsError(
            f"{', '.join(existing)} already exist(s): pass --overwrite or choose another --plot"
        )
    directory.mkdir(parents=True, exist_ok=True)
    _save_atomic(figure_psi(), targets[0])
    _save_atomic(figure_stress(tau_star_pa, density_kg_m3), targets[1])
    return targets


# --------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------


def add_model_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``model`` subcommand (report of the model's numbers and figures)."""
    p = subparsers.add_parser(
        "model",
        help="print the weak-layer model's numbers (Sigma*, tau*, slope window) and figures",
        description=(
            "Print the fold Sigma*, N_C* of the weak-layer fluid-solid transition (eq. 10)"
            " beside the paper's 7.04 / 0.07, the critical stress tau*, the slope window of a"
            " vertical depth and the critical depth at a slope; optionally draw Figs. 1 and 3."
            " tau* is --tau-star-pa (default 480 Pa) or computed from --eta0-pa-s, --a and"
            " --b-per-s2 together; --q-ev, --t-ref-k and --t-k together move it to T."
        ),
    )
    p.add_argument(
        "--tau-star-pa",
        type=float,
        default=None,
        help=f"critical shear stress tau* in Pa (default {DEFAULT_TAU_STAR_PA:g})",
    )
    p.add_argument("--eta0-pa-s", type=float, help="residual liquid viscosity eta0 (Pa s)")
    p.add_argument("--a", type=float, help="erosion constant A (dimensionless)")
    p.add_argument("--b-per-s2", type=float, help="bond kinetics B at T_ref (1/s^2)")
    p.add_argument("--q-ev", type=float, help="activation energy Q of eq. 5 (eV)")
    p.add_argument("--t-ref-k", type=float, help="reference temperature of tau*/B (K)")
    p.add_argument("--t-k", type=float, help="temperature to report tau* at (K)")
    p.add_argument(
        "--density-kg-m3",
        type=float,
        default=DEFAULT_DENSITY_KG_M3,
        help=f"slab density (kg/m^3, default {DEFAULT_DENSITY_KG_M3:g})",
    )
    p.add_argument("--depth-m", type=float, help="vertical slab depth: print its slope window")
    p.add_argument("--slope-deg", type=float, help="slope angle: print its critical depth")
    p.add_argument(
        "--plot", type=Path, metavar="DIR", help=f"write {FIG1_NAME} and {FIG3_NAME} into DIR"
    )
    p.add_argument("--overwrite", action="store_true", help="replace existing figures")
    p.set_defaults(func=run_model)


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (np.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite positive number, got {value}")


def _all_or_none(args: argparse.Namespace, names: tuple[str, ...]) -> bool:
    given = [n for n in names if getattr(args, n) is not None]
    if given and len(given) != len(names):
        flags = ", ".join("--" + n.replace("_", "-") for n in names)
        missing = ", ".join("--" + n.replace("_", "-") for n in names if n not in given)
        raise ValueError(f"{flags} go together: missing {missing}")
    return bool(given)


def settings_from_args(args: argparse.Namespace) -> ModelSettings:
    """Validate the ``model`` options into :class:`ModelSettings` (ValueError if bad)."""
    has_kin = _all_or_none(args, ("eta0_pa_s", "a", "b_per_s2"))
    has_temp = _all_or_none(args, ("q_ev", "t_ref_k", "t_k"))
    if has_kin and args.tau_star_pa is not None:
        raise ValueError("give either --tau-star-pa or the kinetics --eta0-pa-s/--a/--b-per-s2")
    for name in ("tau_star_pa", "eta0_pa_s", "a", "b_per_s2", "t_ref_k", "t_k"):
        _positive("--" + name.replace("_", "-"), getattr(args, name))
    _positive("--density-kg-m3", args.density_kg_m3)
    _positive("--depth-m", args.depth_m)
    if args.q_ev is not None and not (np.isfinite(args.q_ev) and args.q_ev >= 0.0):
        raise ValueError(f"--q-ev must be a finite non-negative energy in eV, got {args.q_ev}")
    if args.slope_deg is not None and not 0.0 <= args.slope_deg < 90.0:
        raise ValueError(f"--slope-deg must be in [0, 90) degrees, got {args.slope_deg}")
    tau = DEFAULT_TAU_STAR_PA if args.tau_star_pa is None else args.tau_star_pa
    return ModelSettings(
        tau_star_pa=tau,
        kinetics=Kinetics(args.eta0_pa_s, args.a, args.b_per_s2) if has_kin else None,
        temperature=TemperatureSpec(args.q_ev, args.t_ref_k, args.t_k) if has_temp else None,
        density_kg_m3=args.density_kg_m3,
        depth_m=args.depth_m,
        slope_deg=args.slope_deg,
    )


def run_model(args: argparse.Namespace) -> int:
    """Run ``hazardmap model``: print the report, write figures; 0 on success, 2 on bad input."""
    try:
        settings = settings_from_args(args)
    except ValueError as err:
        print(f"hazardmap model: error: {err}", file=sys.stderr)
        return 2
    sys.stdout.write(model_report(settings))
    if args.plot is not None:
        try:
            paths = write_figures(
                args.plot,
                effective_critical_stress(settings),
                settings.density_kg_m3,
                overwrite=args.overwrite,
            )
        except (FileExistsError, NotADirectoryError, PermissionError) as err:
            print(f"hazardmap model: error: {err}", file=sys.stderr)
            return 2
        for path in paths:
            print(f"wrote {path}")
    return 0
