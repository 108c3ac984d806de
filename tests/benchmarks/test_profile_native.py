"""benchmarks/profile_native.py's parsing of ``perf report -n --sort dso`` (session 14)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "profile_native.py"

#: A cut of a real report (the 8192² full job, perf at 499 Hz).
REPORT = """\
# Samples: 19K of event 'cpu-clock:ppp'
#
# Overhead       Samples  Shared Object
# ........  ............  .................................................
#
    24.78%          4875  [kernel.kallsyms]
    13.57%          2670  libblosc-d8a221f2.so.1.21.6
    11.49%          2261  isal_zlib.cpython-311-x86_64-linux-gnu.so
     9.46%          1861  [JIT] tid 10699
     0.10%            20  [JIT] tid 10700
     8.90%          1751  libtiff-fb65e6fb.so.6.2.0
     0.01%             2  some_unknown_lib.so
"""


def _module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("profile_native", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_by_library__seconds_from_sample_counts_jit_threads_merged() -> None:
    pn = _module()
    libs = pn.by_library(REPORT.splitlines(), 499.0)
    assert abs(libs["[kernel.kallsyms]"] - 4875 / 499) < 1e-12
    assert abs(libs["[JIT]"] - (1861 + 20) / 499) < 1e-12  # every numba thread as one
    assert set(libs) == {
        "[kernel.kallsyms]",
        "libblosc-d8a221f2.so.1.21.6",
        "isal_zlib.cpython-311-x86_64-linux-gnu.so",
        "[JIT]",
        "libtiff-fb65e6fb.so.6.2.0",
        "some_unknown_lib.so",
    }


def test_table__groups_ordered_by_cpu_with_the_total() -> None:
    pn = _module()
    text = pn.table(pn.by_library(REPORT.splitlines(), 499.0), wall=10.0)
    lines = [line for line in text.splitlines() if line.startswith("| ")]
    assert lines[2].startswith("| kernel (page cache copies, page faults) | 9.77 |")
    assert lines[3].startswith("| ZSTD (GeoTIFF tiles; in rasterio's libblosc) | 5.35 |")
    assert any(line.startswith("| other | 0.00 |") for line in lines)
    total = (4875 + 2670 + 2261 + 1861 + 20 + 1751 + 2) / 499
    assert f"| **all** | **{total:.2f}** |" in text
    assert f"(CPU / wall: {total / 10.0:.2f})" in text
