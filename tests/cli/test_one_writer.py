"""One writer per store: two ``campaign run`` processes started together.

On a missing store and on a partial one, ten times each: exactly one
process does the work (exit 0), the other exits with status 2 and the one
line "is being written by run ..." before doing anything, and the store
ends complete with one run row per process that claimed it.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from aoi_des import campaign_status

#: 10000 SimPy replications of a one-point campaign: about two seconds of work,
#: longer than the spread of the two processes' start-up (the vectorized
#: engine would take milliseconds, and a resumed store plans nothing, so the
#: first process could finish before the second claims the store).
N = 10000
ARGS = ["campaign", "run", "quick_campaign", "--jobs", "1", "--quiet",
        "--set", 'policies=["greedy"]', "--set", "grid.sensing.p_th=[0.9]",
        "--set", "overrides.timing.horizon_slots=2000", "--set", "engine=des",
        "--set", f"replications.count={N}", "--set", "replications.keep=rows"]  # rows deleted
TRIALS = 10


def start(store: Path) -> subprocess.Popen[str]:
    # --force: the source files may change between the seed run and the race
    # (a checkout being edited); it does not take over a live claim.
    return subprocess.Popen([sys.executable, "-m", "aoi_des", *ARGS, "--store", str(store),
                             "--force"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, env={**os.environ, "PYTHONHASHSEED": "0"})


def race(store: Path) -> list[tuple[int, str]]:
    procs = [start(store), start(store)]
    out = []
    for p in procs:
        _, err = p.communicate(timeout=120)
        out.append((p.returncode, err))
    return out


def check(results: list[tuple[int, str]], store: Path, runs_before: int) -> None:
    codes = sorted(rc for rc, _ in results)
    assert codes == [0, 2], results
    (_, err), = [r for r in results if r[0] == 2]
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("aoi-des: error: --store") and "is being written by run" \
        in lines[0], err
    st = campaign_status(store)
    assert st["counts"]["replications_stored"] == N
    runs = st["runs"]
    assert len(runs) == runs_before + 1  # the loser claimed nothing
    assert runs[-1]["status"] == "complete" and runs[-1]["replications_run"] > 0


@pytest.mark.slow
def test_two_runs_on_a_missing_store(tmp_path: Path) -> None:
    for i in range(TRIALS):
        store = tmp_path / f"s{i}.sqlite"
        check(race(store), store, 0)


@pytest.mark.slow
def test_two_runs_on_a_partial_store(tmp_path: Path) -> None:
    seed = tmp_path / "seed.sqlite"
    r = subprocess.run([sys.executable, "-m", "aoi_des", *ARGS, "--store", str(seed)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    con = sqlite3.connect(seed)  # keep the first 50 replications: a partial store
    with con:
        con.execute("DELETE FROM replications WHERE replication >= 50")
        con.execute("UPDATE plans SET status = 'planned', replications = NULL")
    con.close()  # the last connection checkpoints the -wal file into the store
    assert not seed.with_name(seed.name + "-wal").exists()
    for i in range(TRIALS):
        store = tmp_path / f"p{i}.sqlite"
        shutil.copy(seed, store)
        check(race(store), store, 1)
