"""A fixed set of runs gives the numbers it gave before the experiment layer was rebuilt.

``tests/data/run_identity.json`` was written by ``tests/data/make_run_identity.py``
at the commit before ``aoi_des/experiments`` became its sub-packages (one
run path for ``simulate`` and campaigns, the kinds of work as objects, one
interface for rows and accumulators). The script uses the public API only,
so the same script runs at both commits. Every number must be identical,
or within 1e-12 relative where the float accumulators of importance-sampled
scores merge in another chunk order (the chunk sizes come from a timed
pilot, so the last bits of those may move between any two runs) and in the
figures of the spread, whose second moment numpy sums since 0.2.0 (:data:`SPREAD`).
"""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"
sys.path.insert(0, str(DATA))

import make_run_identity  # noqa: E402  (tests/data is not a package)

#: Figures from the spread of the scores. Their second moment has been summed by numpy
#: (pairwise) since 0.2.0 instead of by BLAS's dot, whose threads split the sum, so
#: their last bits moved (within the 1e-12 of ``compare``); the effective sample size
#: sums the weights chunk by chunk (the chunks' sizes follow a timed pilot).
SPREAD = {"std", "se", "half_width", "relative_half_width", "ci_low", "ci_high",
          "dev_exact_se", "dev_approx_se", "diff_se", "diff_std", "half_width_age_s",
          "approx_rel_error_sim_lo_pct", "approx_rel_error_sim_hi_pct",
          "effective_sample_size"}


def _moved(old: Any, new: Any, where: str = "") -> Iterator[str]:
    """The paths of the values that are not the same to the last bit."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in old.keys() & new.keys():
            yield from _moved(old[k], new[k], f"{where}/{k}")
    elif isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new, strict=True)):
            yield from _moved(a, b, f"{where}[{i}]")
    elif old != new:
        yield where


@pytest.mark.slow
def test_the_fixed_runs_give_the_stored_numbers() -> None:
    old = json.loads((DATA / "run_identity.json").read_text())
    new = json.loads(json.dumps(make_run_identity.run_all()))
    _, total, diffs = make_run_identity.compare(old, new)
    assert diffs == []
    assert total > 10_000
    # Every value to the last bit but the spread's figures, and a few more that merge
    # float accumulators in chunk order.
    outside = [w for w in _moved(old, new) if re.sub(r"\[\d+\]$", "", w).rsplit("/", 1)[-1]
               not in SPREAD]
    assert len(outside) <= 20, outside[:5]


def test_one_fixed_run_gives_the_stored_numbers() -> None:
    old = json.loads((DATA / "run_identity.json").read_text())["summary_open_loop"]
    new = json.loads(json.dumps(make_run_identity.CASES["summary_open_loop"]()))
    assert make_run_identity.compare(old, new)[2] == []
