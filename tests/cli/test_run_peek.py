"""``hazardmap run`` looks into the workflow before the stack is imported (issue 13,
session 13): a run with the model layers starts their table's thread first."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from hazardmap.cli import run as cli_run

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('[output]\nlayers = "all"\n', True),
        ('[output]\nlayers = "standard"\n', False),
        ("[output]\nformats = ['netcdf']\n", False),
        ('output = "all"\n', False),  # not a table
        ("[output\nlayers = 'all'\n", False),  # not TOML: the loader says why
        (b"\xff\xfe[output]\n", False),  # not UTF-8
    ],
)
def test_asks_model_layers(tmp_path: Path, text: str | bytes, expected: bool) -> None:
    wf = tmp_path / "wf.toml"
    if isinstance(text, bytes):
        wf.write_bytes(text)
    else:
        wf.write_text(text)
    assert cli_run._asks_model_layers(wf) is expected


def test_asks_model_layers__the_demo_does(tmp_path: Path) -> None:
    assert cli_run._asks_model_layers(REPO / "workflows" / "demo.toml")
    assert not cli_run._asks_model_layers(tmp_path / "missing.toml")
    assert not cli_run._asks_model_layers(tmp_path)  # a directory


def test_asks_model_layers__reads_a_bounded_prefix_only(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    wf = tmp_path / "big.toml"
    wf.write_text('[output]\nlayers = "all"\n' + "# padding\n" * 20)
    monkeypatch.setattr(cli_run, "MAX_WORKFLOW_BYTES", 64)
    assert not cli_run._asks_model_layers(wf)  # larger than the bound: not looked into
    monkeypatch.setattr(cli_run, "MAX_WORKFLOW_BYTES", 4096)
    assert cli_run._asks_model_layers(wf)


def test_asks_model_layers__does_not_wait_on_a_fifo(tmp_path: Path) -> None:
    """A FIFO named as the workflow: no writer ever comes; the peek must not block."""
    fifo = tmp_path / "wf.toml"
    os.mkfifo(fifo)
    assert not cli_run._asks_model_layers(fifo)
