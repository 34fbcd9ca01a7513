"""Exit codes and warnings that scripts rely on.

* ``campaign run`` ending ``partial`` (a point that fails) exits with
  status 3 (``EXIT_PARTIAL``), after storing the other points' results and
  printing the summary line with each failure;
* ``link`` at a position outside the channel model's validity range or the
  UAV's flight envelope prints its numbers, one line ``warning: ...`` on
  stderr, and exits 0.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from aoi_des import campaign_status, campaign_summary
from aoi_des.cli.main import EXIT_PARTIAL, main

#: quick_campaign with one good point and one whose gamma_th no position reaches.
PARTIAL = ["campaign", "run", "quick_campaign", "--jobs", "1", "--set", "grid.sensing.p_th=[0.9]",
           "--set", "grid.radio.snr_threshold_db=[10.0, 80.0]", "--set", "replications.count=20"]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_partial_campaign_exits_3_and_stores_the_other_points(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    store = tmp_path / "p.sqlite"
    rc, out, _ = run(capsys, *PARTIAL, "--store", str(store))
    assert rc == EXIT_PARTIAL == 3
    assert "partial; points 1 done, 1 failed of 2" in out
    assert out.count("  failed: point 1 ") == 2 and "unreachable" in out
    st = campaign_status(store)
    assert [(r["point"], r["status"], r["stored"]) for r in st["pairs"]] == [
        (0, "done", 20), (0, "done", 20), (1, "failed", 0), (1, "failed", 0)]
    df = campaign_summary(store)
    assert (df.loc[df["point"] == 0, "replications"] == 20).all()
    # The store answers the report commands as usual.
    rc, out, _ = run(capsys, "campaign", "summary", "--store", str(store))
    assert rc == 0 and "unreachable" in out


def test_partial_campaign_exits_3_with_json_and_quiet(capsys: pytest.CaptureFixture[str],
                                                      tmp_path: Path) -> None:
    rc, out, _ = run(capsys, *PARTIAL, "--store", str(tmp_path / "j.sqlite"), "--json")
    assert rc == 3 and json.loads(out)["status"] == "partial"
    rc, out, _ = run(capsys, *PARTIAL, "--store", str(tmp_path / "q.sqlite"), "--quiet")
    assert rc == 3 and "failed: point 1" in out


def test_partial_campaign_status_of_the_real_program(tmp_path: Path) -> None:
    p = subprocess.run([sys.executable, "-m", "aoi_des", *PARTIAL, "--store",
                        str(tmp_path / "s.sqlite"), "--quiet"],
                       capture_output=True, text=True, timeout=300, check=False)
    assert p.returncode == 3, p.stderr
    assert "Traceback" not in p.stderr


def test_complete_campaign_exits_0(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rc, out, _ = run(capsys, "campaign", "run", "quick_campaign", "--jobs", "1", "--set",
                     "grid.sensing.p_th=[0.9]", "--set", "replications.count=20", "--store",
                     str(tmp_path / "c.sqlite"))
    assert rc == 0 and ": complete;" in out


@pytest.mark.parametrize(("argv", "expected"), [
    # 10 m: below UMa-AV's 22.5 m and below the envelope's 25 m.
    (["uma_av", "--uav", "100,50,10"], ["h_UT = 10 m", "22.5 m < h_UT <= 300 m",
                                         "flight envelope", "[25, 100] m"]),
    (["uma_av", "--uav", "5000,50,50"], ["d_2D = 5000.25 m", "d_2D <= 4000 m"]),
    # The paper's Al-Hourani model holds at any distance > 0; the envelope does not.
    (["--uav", "100,50,10"], ["height 10 m", "flight envelope"]),
    (["--uav", "3,0,25"], ["inside bs.min_separation_m = 10 m"]),
])
def test_link_warns_outside_the_model_or_the_envelope(
        capsys: pytest.CaptureFixture[str], argv: list[str], expected: list[str]) -> None:
    rc, out, err = run(capsys, "link", *argv)
    assert rc == 0
    assert "snr_db" in out
    assert err.startswith("warning: --uav ") and err.count("\n") == 1
    for text in expected:
        assert text in err
    if "uma_av" not in argv:
        assert "channel" not in err


def test_link_warnings_in_json(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(capsys, "link", "uma_av", "--uav", "100,50,10", "--json")
    assert rc == 0 and err.startswith("warning: ")
    warnings = json.loads(out)["warnings"]
    assert len(warnings) == 2 and "h_UT = 10 m" in warnings[0]


@pytest.mark.parametrize("scenario", ["paper", "uma_av"])
def test_link_inside_the_envelope_is_silent(capsys: pytest.CaptureFixture[str],
                                            scenario: str) -> None:
    rc, out, err = run(capsys, "link", scenario, "--uav", "100,50,50", "--json")
    assert rc == 0 and err == ""
    assert json.loads(out)["warnings"] == []
