"""The machine a benchmark ran on: CPUs, platform, versions and load."""

from __future__ import annotations

import contextlib
import os
import platform
from pathlib import Path
from typing import Any

import joblib
import numpy as np
import simpy

from aoi_des._version import __version__

__all__ = ["load_average", "machine_info"]


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages, to 2 decimals (None where the platform has none).

    The kernel keeps them to about 0.01 (fixed point, 11 bits of fraction):
    more digits only look precise.
    """
    if not hasattr(os, "getloadavg"):
        return None
    return [round(x, 2) for x in os.getloadavg()]


def _cpu_model() -> str:
    model = ""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return model or platform.processor()


def machine_info() -> dict[str, Any]:
    """CPU count and model, platform, Python and library versions, load average."""
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        affinity = os.cpu_count() or 1
    return {"cpu_count": os.cpu_count(), "cpus_usable": affinity, "cpu_model": _cpu_model(),
            "platform": platform.platform(), "python": platform.python_version(),
            "implementation": platform.python_implementation(), "numpy": np.__version__,
            "simpy": simpy.__version__, "joblib": joblib.__version__, "aoi_des": __version__,
            "load_average": load_average()}
