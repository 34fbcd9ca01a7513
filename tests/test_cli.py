"""Tests of the command-line interface (aoi_des.cli).

Most tests call ``aoi_des.cli.main([...])`` and read stdout/stderr with
capsys (fast); a few run the real program in a subprocess
(``python -m aoi_des.cli`` and the ``aoi-des`` console script) to check the
exit status and that no traceback reaches the user.

* help: the top-level help lists the commands; every command and
  sub-command (found by walking the parser, so commands added later are
  covered) answers ``--help``;
* ``scenario show --json``, ``link --json`` and ``plan --policy all --json``
  against the Python API;
* ``--set`` overrides;
* every bad scenario of tests/conftest.py: exit status 2, one line on
  stderr, no traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aoi_des import link_budget, load_scenario

from aoi_des.model import aoi
from aoi_des.cli.main import build_parser, main
from aoi_des.config.link import best_snr_in_envelope

CYCLE_FIELDS = ("task", "start_slot", "sensing_start_slot", "attempts", "generation_slot",
                "transmission_start_slot", "delivery_slot", "success_probability")


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """main(argv) -> (exit status, stdout, stderr); SystemExit (help, argparse) included."""
    try:
        rc = main(list(argv))
    except SystemExit as e:
        rc = int(e.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


def assert_one_line_error(rc: int, out: str, err: str) -> str:
    assert rc == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("aoi-des") and "error: " in lines[0]
    return lines[0]


# --------------------------------------------------------------------------- #
# Help
# --------------------------------------------------------------------------- #
def _command_paths(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()
                   ) -> list[tuple[str, ...]]:
    paths = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                paths.append((*prefix, name))
                paths.extend(_command_paths(sub, (*prefix, name)))
    return paths


COMMANDS = _command_paths(build_parser())


def test_top_level_help_lists_the_commands(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run(capsys, "--help")
    assert rc == 0
    assert "usage: aoi-des" in out
    top = {p[0] for p in COMMANDS}
    assert {"scenario", "link", "plan"} <= top
    for name in top:
        assert name in out


@pytest.mark.parametrize("path", COMMANDS, ids=[" ".join(p) for p in COMMANDS])
def test_every_command_has_help(capsys: pytest.CaptureFixture[str], path: tuple[str, ...]
                                ) -> None:
    rc, out, err = run(capsys, *path, "--help")
    assert rc == 0, err
    assert out.startswith("usage: aoi-des " + " ".join(path))
    assert "--help" in out


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    from aoi_des import __version__

    rc, out, _ = run(capsys, "--version")
    assert rc == 0 and out.strip() == f"aoi-des {__version__}"


def test_no_command_prints_help_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(capsys)
    assert rc == 2 and out == "" and "usage: aoi-des" in err
    rc, out, err = run(capsys, "scenario")
    assert rc == 2 and out == "" and "usage: aoi-des scenario" in err


def test_argparse_errors_are_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    line = assert_one_line_error(*run(capsys, "frobnicate"))
    assert "invalid choice: 'frobnicate'" in line
    line = assert_one_line_error(*run(capsys, "link"))
    assert "--uav" in line
    line = assert_one_line_error(*run(capsys, "plan", "--seed", "x"))
    assert "--seed" in line


# --------------------------------------------------------------------------- #
# scenario
# --------------------------------------------------------------------------- #
def test_scenario_show_json_has_the_scenario_and_derived_values(
    capsys: pytest.CaptureFixture[str], paper
) -> None:
    rc, out, err = run(capsys, "scenario", "show", "--json")
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["scenario"] == json.loads(json.dumps(paper.to_dict()))
    d = doc["derived"]
    assert d["travel_per_slot_m"] == pytest.approx(0.2, rel=1e-12)  # 20 m/s x 10 ms
    assert d["horizon_s"] == pytest.approx(300.0, rel=1e-12)  # 30000 x 10 ms
    # ceil(ln(1 - 0.99) / ln(1 - exp(-0.01 x 25))) = ceil(3.05) = 4
    w = math.ceil(math.log(0.01) / math.log(1 - math.exp(-0.25)))
    assert d["attempts_at_h_min_above_target"] == w == 4
    assert d["data_per_update_at_h_min_bits"] == pytest.approx(w * 20e6, rel=1e-12)
    best, where = best_snr_in_envelope(paper)
    assert d["best_snr_db"] == pytest.approx(best, rel=1e-12)
    np.testing.assert_allclose(d["best_snr_position_m"], where, atol=5e-4)


def test_scenario_show_text(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run(capsys, "scenario", "show", "uma_av")
    assert rc == 0
    assert out.startswith("scenario 'uma_av'")
    for part in ("[timing]", "[uav]", "[channel]", "3gpp-uma-av", "[tasks] N = 5", "derived",
                 "best_snr_db"):
        assert part in out


def test_scenario_validate_and_list(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from aoi_des.config.schema import bundled_dir

    p = tmp_path / "mine.toml"
    p.write_text((bundled_dir() / "paper.toml").read_text())
    rc, out, _ = run(capsys, "scenario", "validate", str(p))
    assert rc == 0 and "valid scenario 'paper' with 5 tasks" in out
    rc, out, _ = run(capsys, "scenario", "validate", str(p), "--json")
    assert rc == 0 and json.loads(out) == {"valid": True, "name": "paper", "tasks": 5}
    rc, out, _ = run(capsys, "scenario", "list", "--json")
    doc = json.loads(out)
    assert rc == 0 and {"paper", "uma_av"} <= set(doc["bundled"])
    assert Path(doc["folder"]) == bundled_dir()
    rc, out, _ = run(capsys, "scenario", "list")
    assert rc == 0 and {"paper", "uma_av"} <= set(out.split())


def test_set_overrides(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(capsys, "scenario", "show", "--json", "--set", "radio.snr_threshold_db=20",
                       "--set", "sensing.p_th=0.999")
    assert rc == 0, err
    sc = json.loads(out)["scenario"]
    assert sc["radio"]["snr_threshold_db"] == 20.0
    assert sc["sensing"]["p_th"] == 0.999
    # A bare word is a string: no quotes needed for a model name.
    rc, out, err = run(capsys, "scenario", "show", "--json", "--set", "channel.model=3gpp-uma-av",
                       "--set", "radio.carrier_hz=2e9")
    assert rc == 0, err
    assert json.loads(out)["scenario"]["channel"]["model"] == "3gpp-uma-av"
    # The whole task list, as a TOML array of inline tables.
    rc, out, err = run(capsys, "scenario", "show", "--json", "--set",
                       "tasks=[{position_m = [60.0, 30.0]}, {position_m = [-50.0, 70.0]}]")
    assert rc == 0, err
    assert json.loads(out)["scenario"]["tasks"] == [{"position_m": [60.0, 30.0]},
                                                    {"position_m": [-50.0, 70.0]}]
    # The same key twice: the last one wins.
    rc, out, _ = run(capsys, "scenario", "show", "--json", "--set", "sensing.p_th=0.9",
                     "--set", "sensing.p_th=0.95")
    assert json.loads(out)["scenario"]["sensing"]["p_th"] == 0.95


@pytest.mark.parametrize(("setting", "expected"), [
    ("sensing.p_th=1.5", ("sensing.p_th = 1.5", "must be in (0, 1)")),
    ("sensing.p_th", ("--set", "'sensing.p_th'", "KEY=VALUE")),
    ("uav.max_speed_mps=fast", ("uav.max_speed_mps", "'fast'", "must be a number")),
    ("timing.horizon_slots=nan", ("timing.horizon_slots", "nan", "must be an integer")),
    ("radio.snr_threshold_db=inf", ("radio.snr_threshold_db", "inf", "finite")),
    ("sensing.attempt_slots=true", ("sensing.attempt_slots", "True", "integer")),
    ("sensing.attempt_slots=2.0", ("sensing.attempt_slots", "2.0", "integer")),
    ("sensing.p_thh=0.9", ("sensing.p_thh", "did you mean 'sensing.p_th'")),
    ("uav.min_height_m=150", ("uav.min_height_m", "150", "uav.max_height_m")),
    ("radio.snr_threshold_db=80", ("radio.snr_threshold_db", "80.0", "unreachable")),
])
def test_bad_set_values(capsys: pytest.CaptureFixture[str], setting: str,
                        expected: tuple[str, ...]) -> None:
    line = assert_one_line_error(*run(capsys, "scenario", "show", "--set", setting))
    for part in expected:
        assert part in line


def test_bad_scenario_through_the_cli(capsys: pytest.CaptureFixture[str], bad_scenario) -> None:
    for command in (("scenario", "validate"), ("scenario", "show"), ("plan",)):
        line = assert_one_line_error(*run(capsys, *command, bad_scenario.source))
        assert line.startswith("aoi-des: error: ")
        for part in bad_scenario.expected:
            assert part in line, f"{part!r} not in {line!r}"


# --------------------------------------------------------------------------- #
# link
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("scenario", ["paper", "uma_av"])
def test_link_json_equals_link_budget(capsys: pytest.CaptureFixture[str], scenario: str) -> None:
    rc, out, err = run(capsys, "link", scenario, "--uav", "100,50,60", "--json")
    assert rc == 0, err
    doc = json.loads(out)
    sc = load_scenario(scenario)
    lb = link_budget(sc, np.array([100.0, 50.0, 60.0]))
    assert doc["scenario"] == scenario and doc["channel"] == sc.channel.model
    assert doc["uav_m"] == [100.0, 50.0, 60.0]
    for key in ("distance_m", "elevation_deg", "los_probability", "pathloss_db", "snr_db",
                "rate_bps"):
        assert doc[key] == pytest.approx(float(getattr(lb, key)), rel=1e-12), key
    assert doc["distance_m"] == pytest.approx(math.sqrt(100**2 + 50**2 + 35**2), rel=1e-12)
    assert doc["bits_per_slot"] == pytest.approx(float(lb.rate_bps) * 0.01, rel=1e-12)
    assert doc["meets_snr_threshold"] == bool(lb.snr_db >= sc.radio.snr_threshold_db)


def test_link_text_and_set(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, _ = run(capsys, "link", "--uav", "100,50,60", "--set", "radio.tx_power_dbm=33")
    assert rc == 0 and "link budget, scenario 'paper', channel al-hourani" in out
    snr = float(next(ln.split()[1] for ln in out.splitlines() if ln.strip().startswith("snr_db")))
    base = float(link_budget(load_scenario("paper"), np.array([100.0, 50.0, 60.0])).snr_db)
    assert snr == pytest.approx(base + 10.0, abs=1e-4)  # +10 dB of power, 6 digits printed


@pytest.mark.parametrize("point", ["1,2", "a,b,c", "1,2,3,4", "1,nan,3", "1,inf,3", ""])
def test_link_bad_point(capsys: pytest.CaptureFixture[str], point: str) -> None:
    line = assert_one_line_error(*run(capsys, "link", "--uav", point))
    assert "--uav" in line and "X,Y,Z" in line


def test_link_at_the_antenna_is_a_user_error(capsys: pytest.CaptureFixture[str]) -> None:
    line = assert_one_line_error(*run(capsys, "link", "--uav", "0,0,25", "--json"))
    assert "--uav" in line


# --------------------------------------------------------------------------- #
# plan
# --------------------------------------------------------------------------- #
def test_plan_all_json_structure(capsys: pytest.CaptureFixture[str]) -> None:
    T = 8000
    rc, out, err = run(capsys, "plan", "--policy", "all", "--json", "--set",
                       f"timing.horizon_slots={T}")
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["scenario"] == "paper" and doc["horizon_slots"] == T
    assert set(doc["policies"]) == {"dp", "greedy", "random"}
    sc = load_scenario("paper", {"timing.horizon_slots": T})
    values = {}
    for name, rec in doc["policies"].items():
        assert isinstance(rec["cycles"], list) and len(rec["cycles"]) >= 1
        for c in rec["cycles"]:
            for f in CYCLE_FIELDS:
                assert f in c, (name, f)
            for f in CYCLE_FIELDS[:-1]:
                assert isinstance(c[f], int), (name, f)
            assert 0 <= c["task"] < sc.n_tasks
            assert c["start_slot"] <= c["sensing_start_slot"] <= c["generation_slot"]
            assert c["generation_slot"] <= c["transmission_start_slot"] < c["delivery_slot"] <= T
            assert sc.sensing.p_th <= c["success_probability"] <= 1.0
        starts = [c["start_slot"] for c in rec["cycles"]]
        ends = [c["delivery_slot"] for c in rec["cycles"]]
        assert starts == [0, *ends[:-1]]  # contiguous
        e = rec["expected_total_aoi"]
        assert set(e) == {"exact", "approx"}
        assert isinstance(e["exact"], float) and isinstance(e["approx"], float)
        # The exact value is the one of the printed cycles.
        arr = {k: np.array([c[k] for c in rec["cycles"]])
               for k in ("task", "generation_slot", "delivery_slot", "success_probability")}
        per = aoi.per_task_expected_total_aoi(arr["task"], arr["generation_slot"],
                                              arr["delivery_slot"], arr["success_probability"],
                                              sc.n_tasks, T)
        assert e["exact"] == pytest.approx(float(per.sum()), rel=1e-12)
        assert sum(rec["expected_task_aoi"].values()) == pytest.approx(e["exact"], rel=1e-12)
        assert set(rec["expected_task_aoi"]) == set(sc.task_names)
        assert sum(v for k, v in rec["time_split"].items()
                   if k != "sensing_to_transmission_ratio") == T
        assert rec["reason"] == "" and rec["dropped_cycles"] == 0
        values[name] = e["exact"]
    assert doc["policies"]["random"]["seed"] == 0
    assert doc["policies"]["dp"]["seed"] is None
    assert values["dp"] <= values["greedy"] < values["random"]


def test_plan_text_and_empty_plan(capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = run(capsys, "plan", "--policy", "greedy", "--set", "timing.horizon_slots=10")
    assert rc == 0, err
    assert "== policy greedy: 0 cycles" in out
    assert "no update cycle fits in the horizon T = 10 slots" in out
    assert "exact 275 slots" in out  # 5 tasks x (1 + ... + 10), no update
    rc, out, err = run(capsys, "plan", "--policy", "greedy", "--json", "--set",
                       "timing.horizon_slots=10")
    rec = json.loads(out)["policies"]["greedy"]
    assert rec["cycles"] == [] and rec["expected_total_aoi"]["exact"] == 275.0
    assert rec["time_split"]["sensing_to_transmission_ratio"] is None
    assert "no update cycle fits" in rec["reason"]


def test_plan_unknown_policy(capsys: pytest.CaptureFixture[str]) -> None:
    line = assert_one_line_error(*run(capsys, "plan", "--policy", "best"))
    assert "--policy 'best'" in line and "dp, greedy, random, all" in line
    line = assert_one_line_error(*run(capsys, "plan", "--cycle-method", "simplex"))
    assert "--cycle-method" in line


# --------------------------------------------------------------------------- #
# Real processes
# --------------------------------------------------------------------------- #
def _module_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "aoi_des", *args]


def test_subprocess_success_and_json() -> None:
    r = subprocess.run(_module_cmd("scenario", "list", "--json"), capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    assert "paper" in json.loads(r.stdout)["bundled"]


def test_subprocess_bad_file_exit_2_one_line_no_traceback(tmp_path: Path) -> None:
    from aoi_des.config.schema import bundled_dir

    p = tmp_path / "bad.toml"
    p.write_text((bundled_dir() / "paper.toml").read_text().replace("p_th = 0.99", "p_th = 1.5"))
    r = subprocess.run(_module_cmd("plan", str(p)), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stdout == ""
    assert "Traceback" not in r.stderr
    assert r.stderr.splitlines() == ["aoi-des: error: sensing.p_th = 1.5: must be in (0, 1)"]


def test_console_script_missing_file(tmp_path: Path) -> None:
    script = Path(sys.executable).parent / "aoi-des"
    if not script.exists():
        pytest.skip("console script not installed next to the interpreter")
    missing = tmp_path / "nope.toml"
    r = subprocess.run([str(script), "scenario", "validate", str(missing)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert r.stderr.splitlines() == [f"aoi-des: error: file = '{missing}': no such file"]
    r = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "plan" in r.stdout
