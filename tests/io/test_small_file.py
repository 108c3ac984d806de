"""Workflow files are read with a bound: a regular file of at most 1 MiB, never a FIFO or a
device (a shared workflow path must not hang the run or fill its memory)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hazardmap.exceptions import WorkflowError
from hazardmap.io import small_file
from hazardmap.io.small_file import (
    MAX_WORKFLOW_BYTES,
    FileTooLargeError,
    NotRegularFileError,
    read_small_file,
)
from hazardmap.workflow import load_workflow

BASE = '[dem]\npath = "dem.tif"\n\n[[scenario]]\nname = "a"\ndepth_m = 0.4\n'


def test_reads_a_file_up_to_the_bound(tmp_path: Path) -> None:
    path = tmp_path / "wf.toml"
    path.write_bytes(b"x" * 100)
    assert read_small_file(path, 100) == b"x" * 100
    with pytest.raises(FileTooLargeError, match="more than 99 bytes"):
        read_small_file(path, 99)


def test_refuses_fifo_directory_and_device(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)  # no writer: a blocking open would wait forever
    with pytest.raises(NotRegularFileError, match="FIFO, device or socket"):
        read_small_file(fifo, 10)
    with pytest.raises(NotRegularFileError, match="a directory"):
        read_small_file(tmp_path, 10)
    if Path("/dev/zero").exists():  # endless: refused before a byte is read
        with pytest.raises(NotRegularFileError):
            read_small_file(Path("/dev/zero"), 10)
    with pytest.raises(FileNotFoundError):
        read_small_file(tmp_path / "missing", 10)


def test_loader_refuses_a_huge_workflow_naming_the_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "wf.toml"
    path.write_text(BASE + "# padding\n" * 200)
    monkeypatch.setattr("hazardmap.workflow.parse.MAX_WORKFLOW_BYTES", 1024)
    with pytest.raises(WorkflowError, match=r"wf\.toml: larger than 1 KiB"):
        load_workflow(path)
    monkeypatch.setattr("hazardmap.workflow.parse.MAX_WORKFLOW_BYTES", 1 << 20)
    assert load_workflow(path).scenarios[0].name == "a"  # under the bound: read as before


def test_loader_refuses_a_fifo(tmp_path: Path) -> None:
    fifo = tmp_path / "wf.toml"
    os.mkfifo(fifo)
    with pytest.raises(WorkflowError, match=r"wf\.toml: .*FIFO.*not a regular file"):
        load_workflow(fifo)


def test_bound_is_far_above_the_shipped_workflows() -> None:
    shipped = Path(__file__).parents[2] / "workflows"
    assert max(p.stat().st_size for p in shipped.glob("*.toml")) * 100 < MAX_WORKFLOW_BYTES
    assert small_file.MAX_WORKFLOW_BYTES == 1 << 20


def test_run_of_dev_zero_exits_with_a_message(tmp_path: Path) -> None:
    """The console command on an endless device: a clear refusal, not a hang."""
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero here")
    proc = subprocess.run(
        [sys.executable, "-m", "hazardmap.cli", "run", "/dev/zero", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode != 0
    assert "/dev/zero" in proc.stderr and "not a regular file" in proc.stderr
    assert not (tmp_path / "o").exists()
