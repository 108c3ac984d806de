"""Tests for the ``hazardmap model`` report, its figures and its argparse hook."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from hazardmap import model_report as mr
from hazardmap.kernels import weak_layer as wl


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="hazardmap")
    sub = parser.add_subparsers(dest="command", required=True)
    mr.add_model_parser(sub)
    args = parser.parse_args(["model", *argv])
    assert args.func is mr.run_model
    return int(args.func(args))


def test_report__prints_computed_fold_beside_paper(capsys: pytest.CaptureFixture[str]) -> None:
    assert _run([]) == 0
    out = capsys.readouterr().out
    fold = wl.sigma_star()
    assert f"Sigma* = {fold.sigma_star:.6f}" in out
    assert f"N_C*   = {fold.nc_star:.6f}" in out
    assert "paper: 7.04" in out and "paper: ~0.07" in out
    assert "tau* = 480.0 Pa" in out
    assert "0.3262 m" in out  # h_crit at 45° for ρ 300, τ* 480


def test_report__depth_window_and_slope_depth(capsys: pytest.CaptureFixture[str]) -> None:
    assert _run(["--depth-m", "0.4", "--slope-deg", "30", "--density-kg-m3", "300"]) == 0
    out = capsys.readouterr().out
    assert "27.32 - 62.68 deg" in out and "integer degrees 28 - 62" in out
    h30 = 2 * 480 / (300 * 9.81 * np.sin(np.radians(60)))
    assert f"critical vertical depth {h30:.4f} m" in out
    assert _run(["--depth-m", "0.2"]) == 0
    assert "empty window" in capsys.readouterr().out


def test_report__tau_star_from_kinetics_and_temperature(
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = ["--eta0-pa-s", "10", "--a", "0.3", "--b-per-s2", "2000"]
    assert _run([*argv, "--q-ev", "0.5", "--t-ref-k", "268", "--t-k", "258"]) == 0
    out = capsys.readouterr().out
    tau_ref = float(wl.critical_stress(10.0, 0.3, 2000.0))
    tau_t = float(wl.critical_stress(10.0, 0.3, wl.kinetic_rate(2000.0, 0.5, 268.0, 258.0)))
    assert f"= {tau_ref:.4g} Pa" in out
    assert f"tau*(T) = {tau_t:.4g} Pa" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--eta0-pa-s", "10", "--a", "0.3"], "missing --b-per-s2"),
        (["--tau-star-pa", "480", "--eta0-pa-s", "1", "--a", "1", "--b-per-s2", "1"], "either"),
        (["--density-kg-m3", "-300"], "--density-kg-m3 must be"),
        (["--q-ev", "0.5", "--t-k", "260"], "missing --t-ref-k"),
        (["--slope-deg", "95"], "--slope-deg must be in"),
    ],
)
def test_run_model__bad_options_exit_2_with_message(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _run(argv) == 2
    captured = capsys.readouterr()
    assert message in captured.err and captured.out == ""


def test_plot__writes_readable_pngs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_dir = tmp_path / "figs"
    assert _run(["--plot", str(out_dir)]) == 0
    for name in (mr.FIG1_NAME, mr.FIG3_NAME):
        path = out_dir / name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert path.stat().st_size > 20_000
        img = imread(path)
        assert img.ndim == 3 and img.shape[0] > 400 and img.shape[1] > 600
        assert img.std() > 0.05  # not blank
    assert sorted(p.name for p in out_dir.iterdir()) == [mr.FIG1_NAME, mr.FIG3_NAME]
    assert str(out_dir / mr.FIG1_NAME) in capsys.readouterr().out


def test_plot__refuses_to_overwrite_unless_asked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / mr.FIG3_NAME).write_bytes(b"keep me")
    assert _run(["--plot", str(tmp_path)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (tmp_path / mr.FIG3_NAME).read_bytes() == b"keep me"
    assert not (tmp_path / mr.FIG1_NAME).exists()
    assert _run(["--plot", str(tmp_path), "--overwrite"]) == 0
    assert (tmp_path / mr.FIG3_NAME).read_bytes()[:4] == b"\x89PNG"


def test_model_report__function_matches_settings() -> None:
    text = mr.model_report(mr.ModelSettings(tau_star_pa=600.0, density_kg_m3=250.0))
    assert "tau* = 600.0 Pa" in text
    h45 = 2 * 600 / (250 * 9.81)
    assert f"{h45:.4f} m" in text
