"""The cores this process may use (no numerical imports: the picture worker imports it)."""

from __future__ import annotations

import os


def usable_threads() -> int:
    """Cores this process may run on."""
    has_affinity = hasattr(os, "sched_getaffinity")  # Linux
    return len(os.sched_getaffinity(0)) if has_affinity else os.cpu_count() or 1
