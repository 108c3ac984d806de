"""The console script's quick exit (issue 13, session 7): main's exit code and output, the
exit handlers run, the full teardown kept while another thread works."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import netCDF4

REPO = Path(__file__).resolve().parents[2]

#: argv[1]: marker an exit handler writes; argv[2]: "thread" to leave a worker thread
#: running past the end of the run (it waits for the committed output, then 1 s more);
#: argv[3:]: the hazardmap command line.
SCRIPT = """
import atexit, os, sys, threading, time
from pathlib import Path
marker, mode, argv = Path(sys.argv[1]), sys.argv[2], sys.argv[3:]
atexit.register(lambda: marker.write_text("exit handler ran"))
atexit.register(
    lambda: marker.with_suffix(".boto3").write_text(
        f"{'boto3' in sys.modules} {sys.modules.get('boto3')}"
    )
)
atexit.register(
    lambda: marker.with_suffix(".distributed").write_text(
        f"{'distributed' in sys.modules} {sys.modules.get('distributed') is None}"
    )
)
atexit.register(
    lambda: marker.with_suffix(".cffi").write_text(
        f"{'cffi' in sys.modules} {sys.modules.get('cffi') is None} {'pycparser' in sys.modules}"
    )
)
atexit.register(
    lambda: marker.with_suffix(".optimize").write_text(str("scipy.optimize" in sys.modules))
)
atexit.register(
    lambda: marker.with_suffix(".blas").write_text(os.environ.get("OPENBLAS_NUM_THREADS", "-"))
)
import gc
atexit.register(
    lambda: marker.with_suffix(".gc").write_text(
        f"{gc.isenabled()} {gc.get_freeze_count() > 100000}"
    )
)
if mode == "thread":
    def late() -> None:
        done = marker.parent / "out" / "hazard.nc"
        for _ in range(6000):
            if done.exists():
                break
            time.sleep(0.05)
        time.sleep(1.0)
        marker.with_suffix(".thread").write_text("thread finished")
    threading.Thread(target=late).start()
sys.argv = ["hazardmap", *argv]
from hazardmap.cli.main import console_main
console_main()
"""


def _run(
    tmp_path: Path, mode: str, *argv: str, blas: str | None = None
) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    env.pop("COVERAGE_PROCESS_START", None)
    env.pop("OPENBLAS_NUM_THREADS", None)
    if blas is not None:
        env["OPENBLAS_NUM_THREADS"] = blas
    marker = tmp_path / "marker.txt"
    cmd = [sys.executable, "-c", SCRIPT, str(marker), mode, *argv]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)


def _workflow(tmp_path: Path) -> Path:
    wf = tmp_path / "small.toml"
    wf.write_text(
        '[dem]\nsynthetic = "cone"\nsize = 40\n[[scenario]]\nname = "a"\ndepth_m = 0.5\n'
        f'[output]\ndir = "{tmp_path / "out"}"\nformats = ["netcdf", "geotiff"]\n'
    )
    return wf


def test_a_run_exits_quickly_with_its_output_and_exit_handlers(tmp_path: Path) -> None:
    p = _run(tmp_path, "plain", "run", str(_workflow(tmp_path)))
    assert p.returncode == 0, p.stderr
    assert "outputs in" in p.stdout.splitlines()[-1]  # the last line was flushed
    assert (tmp_path / "out" / "hazard.nc").is_file()
    assert (tmp_path / "marker.txt").read_text() == "exit handler ran"
    assert (tmp_path / "marker.boto3").read_text() == "True None"  # kept out (S3: unused)
    # no --scheduler: dask.distributed kept out too (the NetCDF writer would import it)
    assert (tmp_path / "marker.distributed").read_text() == "True True"
    # numba's cffi support kept out: no C parser imported (the run's kernels ran)
    assert (tmp_path / "marker.cffi").read_text() == "True True False"
    assert (tmp_path / "marker.blas").read_text() == "1"  # OpenBLAS: one thread, no spinning
    # Σ* without scipy.optimize (session 14: 0.15-0.36 s of the start)
    assert (tmp_path / "marker.optimize").read_text() == "False"
    assert (tmp_path / "marker.gc").read_text() == "True True"  # the imports frozen, gc back on


def test_a_user_set_openblas_thread_count_is_kept(tmp_path: Path) -> None:
    p = _run(tmp_path, "plain", "run", str(_workflow(tmp_path)), blas="2")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "marker.blas").read_text() == "2"


def test_names_scheduler__the_option_and_its_abbreviations_only() -> None:
    from hazardmap.cli.main import _names_scheduler

    assert _names_scheduler("--scheduler") and _names_scheduler("--scheduler=tcp://h:8786")
    assert _names_scheduler("--sched")
    assert not _names_scheduler("--overwrite") and not _names_scheduler("scheduler.toml")
    assert not _names_scheduler("--") and not _names_scheduler("-s")


def test_a_chunked_run_computes_on_dask_without_distributed(tmp_path: Path) -> None:
    """dask asks for a distributed client before each compute; kept out, it finds none."""
    wf = _workflow(tmp_path)
    p = _run(tmp_path, "plain", "run", str(wf), "--chunk-size", "256", "--overwrite")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "marker.distributed").read_text() == "True True"
    with netCDF4.Dataset(tmp_path / "out" / "hazard.nc") as nc:
        assert nc["hazard_class"][:].count() > 0


def test_an_error_keeps_mains_exit_code_and_message(tmp_path: Path) -> None:
    p = _run(tmp_path, "plain", "run", str(tmp_path / "missing.toml"))
    assert p.returncode not in (0, 1), p.stderr  # a hazardmap error code, not a crash
    assert "hazardmap: error:" in p.stderr and "missing.toml" in p.stderr
    assert (tmp_path / "marker.txt").read_text() == "exit handler ran"


def test_a_working_thread_gets_the_full_teardown(tmp_path: Path) -> None:
    p = _run(tmp_path, "thread", "run", str(_workflow(tmp_path)))
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "marker.thread").read_text() == "thread finished"
    assert (tmp_path / "marker.txt").read_text() == "exit handler ran"


def test_frozen_imports__collector_off_inside_then_frozen_and_restored() -> None:
    import gc

    from hazardmap.cli.common import frozen_imports

    assert gc.isenabled()
    try:
        with frozen_imports():
            assert not gc.isenabled()
            kept = [object()]
        assert gc.isenabled() and gc.get_freeze_count() > 0
        gc.disable()
        with frozen_imports():
            pass
        assert not gc.isenabled()  # the state before the block comes back
    finally:
        gc.enable()
        gc.unfreeze()
    assert kept
