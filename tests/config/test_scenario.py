"""Tests of scenario loading (aoi_des.config: sections, schema, scenario) through the Python API.

* Table I of the paper: every value of ``scenarios/paper.toml`` asserted.
* Bundled scenarios load from the source tree and from a built wheel.
* Overrides (``load_scenario(name, {...})``, ``with_overrides``), frozen
  dataclasses, ``to_dict`` round trips.
* Bad input: the table ``BAD_CASES`` of tests/conftest.py (one bad file per
  way of getting a scenario wrong, also run through the CLI in
  tests/cli/test_cli.py); each error is one line that names the field and the
  value.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from aoi_des import AoiDesError, ScenarioError, bundled_names, load_scenario
from aoi_des.config.link import best_snr_in_envelope
from aoi_des.config.scenario import Scenario, scenario_from_dict
from aoi_des.config.schema import bundled_dir, parse_override
from aoi_des.config.sections import SECTIONS, Sensing, Task, Timing, Uav
from aoi_des.errors import UnknownKeyError
from aoi_des.model.channel import AlHouraniChannel, Tr36777Channel


# --------------------------------------------------------------------------- #
# Table I and the bundled scenarios
# --------------------------------------------------------------------------- #
def test_paper_toml_holds_every_table_i_value(paper: Scenario) -> None:
    # Table I of the paper, row by row (exact: these are the file's literals).
    assert paper.uav.max_height_m == 100.0  # h_max = 100 m
    assert paper.uav.min_height_m == 25.0  # h_min = 25 m (labelled h_max in the table: a typo)
    assert paper.uav.max_speed_mps == 20.0  # v_max = 20 m/s
    assert paper.timing.slot_s == 0.01  # 10 ms
    assert paper.sensing.attempt_slots == 2  # t0 = 2 slots
    assert paper.n_tasks == 5  # N = 5
    assert paper.bs.position_m[2] == 25.0  # H = 25 m
    assert paper.bs.position_m[:2] == (0.0, 0.0)  # BS at (0, 0, H)
    assert paper.sensing.xi_per_m == 0.01  # xi = 0.01
    assert paper.sensing.data_per_attempt_bits == 20e6  # 20 Mb per data sensing
    assert paper.radio.bandwidth_hz == 1e6  # W_B = 1 MHz
    # The paper's channel model.
    assert paper.channel.model == "al-hourani"
    assert isinstance(paper.channel_model, AlHouraniChannel)
    # Types: integers stay integers.
    assert isinstance(paper.sensing.attempt_slots, int)
    assert isinstance(paper.timing.horizon_slots, int)


def test_derived_values_of_the_paper_scenario(paper: Scenario) -> None:
    assert paper.step_m == pytest.approx(20.0 * 0.01, rel=1e-15)  # 0.2 m per slot
    assert paper.task_names == ("A", "B", "C", "D", "E")
    np.testing.assert_array_equal(paper.task_positions_m[:, 2], 0.0)
    np.testing.assert_array_equal(paper.bs_position_m, [0.0, 0.0, 25.0])
    assert paper.horizon_slots == paper.timing.horizon_slots


def test_bundled_scenarios_load(paper: Scenario, uma_av: Scenario) -> None:
    assert {"paper", "uma_av"} <= set(bundled_names())
    assert (bundled_dir() / "paper.toml").is_file()
    assert paper.name == "paper"
    assert uma_av.name == "uma_av"
    assert load_scenario(None) == paper  # the default scenario is the paper's
    assert isinstance(uma_av.channel_model, Tr36777Channel)
    assert uma_av.channel.model == "3gpp-uma-av"
    # Only the channel (and its carrier) differ from the paper's scenario.
    assert uma_av.tasks == paper.tasks
    assert uma_av.uav == paper.uav
    assert uma_av.sensing == paper.sensing


def test_bundled_scenarios_load_from_a_built_wheel(tmp_path: Path) -> None:
    """The wheel carries scenarios/ as aoi_des/scenarios; load them from an unpacked wheel."""
    pytest.importorskip("hatchling")
    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "wheel"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(root), "--no-deps", "--no-build-isolation",
         "-q", "-w", str(out)], capture_output=True, text=True, timeout=120)
    if r.returncode != 0:
        pytest.skip(f"cannot build a wheel here: {r.stderr.strip()[-300:]}")
    (whl,) = out.glob("*.whl")
    names = zipfile.ZipFile(whl).namelist()
    assert "aoi_des/scenarios/paper.toml" in names
    assert "aoi_des/scenarios/uma_av.toml" in names
    site = tmp_path / "site"
    zipfile.ZipFile(whl).extractall(site)  # a pure-Python wheel installs by unpacking
    code = ("import aoi_des, aoi_des.config.schema as io; "
            "print(aoi_des.__file__); print(io.bundled_dir()); "
            "print(aoi_des.load_scenario('paper').n_tasks, aoi_des.load_scenario('uma_av').name)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=tmp_path, env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"},
                       timeout=60)
    assert r.returncode == 0, r.stderr
    file_, folder, loaded = r.stdout.splitlines()
    assert Path(file_).is_relative_to(site)  # the unpacked wheel, not the source tree
    assert Path(folder) == site / "aoi_des" / "scenarios"
    assert loaded == "5 uma_av"


# --------------------------------------------------------------------------- #
# Overrides, immutability, round trips
# --------------------------------------------------------------------------- #
def test_override_through_load_scenario(paper: Scenario) -> None:
    sc = load_scenario("paper", {"radio.snr_threshold_db": 20})
    assert sc.radio.snr_threshold_db == 20.0
    assert isinstance(sc.radio.snr_threshold_db, float)  # an int is accepted for a float field
    # Everything else as in the file.
    assert sc.radio.bandwidth_hz == paper.radio.bandwidth_hz
    assert dataclasses.replace(sc, radio=paper.radio) == paper


def test_several_overrides_and_a_bare_word_model(paper: Scenario) -> None:
    sc = load_scenario("paper", {"channel.model": "3gpp-uma-av", "radio.carrier_hz": 2e9,
                                 "sensing.p_th": 0.999, "timing.horizon_slots": 8000})
    assert isinstance(sc.channel_model, Tr36777Channel)
    assert sc.sensing.p_th == 0.999
    assert sc.horizon_slots == 8000
    assert paper.horizon_slots == 30000  # the cached session scenario is untouched


def test_override_errors_name_the_key() -> None:
    with pytest.raises(UnknownKeyError, match=r"radio\.snr_thresold_db: unknown key; "
                                              r"did you mean 'radio\.snr_threshold_db'"):
        load_scenario("paper", {"radio.snr_thresold_db": 20})
    with pytest.raises(ScenarioError, match=r"sensing\.p_th = 1\.5: must be in \(0, 1\)"):
        load_scenario("paper", {"sensing.p_th": 1.5})
    with pytest.raises(ScenarioError, match=r"a\.b\.c = 1: override keys have the form"):
        load_scenario("paper", {"a.b.c": 1})
    with pytest.raises(ScenarioError, match=r"tasks\.0\.position_m.*cannot be overridden one"):
        load_scenario("paper", {"tasks.0.position_m": [1.0, 2.0]})


def test_override_of_the_whole_task_list(paper: Scenario) -> None:
    sc = paper.with_overrides({"tasks": [{"position_m": [60.0, 30.0]},
                                         {"position_m": [-5.0, 70.0], "name": "Z"}]})
    assert sc.tasks == (Task((60.0, 30.0)), Task((-5.0, 70.0), "Z"))
    assert sc.task_names == ("task0", "Z")
    assert load_scenario("paper", {"tasks": [{"position_m": [60.0, 30.0]}]}).n_tasks == 1
    # The replacement list is validated like the file's.
    with pytest.raises(ScenarioError, match=r"^tasks = \[\]: at least one"):
        paper.with_overrides({"tasks": []})
    with pytest.raises(ScenarioError, match=r"^tasks\[1\]\.position_m = \[1\.0, 2\.0\]: dupl"):
        paper.with_overrides({"tasks": [{"position_m": [1.0, 2.0]}, {"position_m": [1.0, 2.0]}]})
    with pytest.raises(UnknownKeyError, match=r"tasks\[0\]\.positon_m"):
        paper.with_overrides({"tasks": [{"positon_m": [1.0, 2.0]}]})


def test_the_bs_subchannels_point_to_the_fleet_section() -> None:
    # The paper's wording puts the subchannels at the BS; the key is in [fleet].
    with pytest.raises(UnknownKeyError, match=r"^bs\.subchannels: unknown key; did you mean "
                                              r"'fleet\.subchannels'\?"):
        load_scenario("paper", {"bs.subchannels": 2})
    assert load_scenario("paper", {"fleet.subchannels": 2}).fleet.subchannels == 2


def test_misspelt_section_in_override_suggests_a_full_key() -> None:
    with pytest.raises(UnknownKeyError, match=r"did you mean 'sensing\.p_th'"):
        load_scenario("paper", {"sensig.p_th": 0.9})


def test_with_overrides_returns_a_new_validated_scenario(paper: Scenario) -> None:
    sc = paper.with_overrides({"sensing.p_th": 0.9, "timing.horizon_slots": 5000})
    assert sc is not paper
    assert (sc.sensing.p_th, sc.horizon_slots) == (0.9, 5000)
    assert (paper.sensing.p_th, paper.horizon_slots) == (0.99, 30000)
    assert paper.with_overrides({}) == paper
    with pytest.raises(ScenarioError, match=r"sensing\.p_th = 0\.0"):
        paper.with_overrides({"sensing.p_th": 0.0})


def test_scenarios_are_frozen(paper: Scenario) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.name = "x"  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.timing.slot_s = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.sensing.p_th = 0.5  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.tasks[0].position_m = (0.0, 0.0)  # type: ignore[misc]
    for sec in SECTIONS:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(getattr(paper, sec), dataclasses.fields(getattr(paper, sec))[0].name, 1)
    # Tuples, not lists: the positions cannot be changed in place either.
    assert isinstance(paper.tasks, tuple)
    assert isinstance(paper.uav.start_m, tuple)


@pytest.mark.parametrize("name", ["paper", "uma_av"])
def test_to_dict_round_trip(name: str) -> None:
    sc = load_scenario(name)
    _ = sc.channel_model, sc.task_positions_m  # fill the cached properties first
    doc = sc.to_dict()
    assert scenario_from_dict(doc) == sc
    # Plain data: lists, no tuples, every section and field -- except the default layout
    # (the task list as given) and the default fleet (the paper's one UAV), left out so
    # that the digests of such scenarios are those they had before layouts and fleets
    # existed.
    assert isinstance(doc["tasks"], list) and isinstance(doc["uav"]["start_m"], list)
    assert "layout" not in doc and "fleet" not in doc and "uavs" not in doc
    for sec, cls in SECTIONS.items():
        if sec not in ("layout", "fleet"):
            assert set(doc[sec]) == {f.name for f in dataclasses.fields(cls)}
    assert pickle.loads(pickle.dumps(sc)) == sc


def test_round_trip_keeps_overrides() -> None:
    sc = load_scenario("paper", {"sensing.p_th": 0.95, "radio.snr_threshold_db": 15.5})
    again = scenario_from_dict(sc.to_dict())
    assert again == sc
    assert again.radio.snr_threshold_db == 15.5


def test_parse_override_reads_toml_values() -> None:
    assert parse_override("sensing.p_th=0.999") == ("sensing.p_th", 0.999)
    assert parse_override("timing.horizon_slots = 8000") == ("timing.horizon_slots", 8000)
    assert parse_override("uav.start_m=[0, 0, 50]") == ("uav.start_m", [0, 0, 50])
    assert parse_override("channel.model=3gpp-uma-av") == ("channel.model", "3gpp-uma-av")
    assert parse_override('channel.model="urban"') == ("channel.model", "urban")
    assert parse_override("radio.snr_threshold_db=true") == ("radio.snr_threshold_db", True)
    key, v = parse_override("sensing.xi_per_m=nan")
    assert key == "sensing.xi_per_m" and math.isnan(v)
    with pytest.raises(ScenarioError, match="KEY=VALUE"):
        parse_override("sensing.p_th")


# --------------------------------------------------------------------------- #
# Bad input
# --------------------------------------------------------------------------- #
def test_bad_scenario_is_one_line_naming_field_and_value(bad_scenario) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad_scenario.source)
    msg = str(info.value)
    assert "\n" not in msg
    for part in bad_scenario.expected:
        assert part in msg, f"{part!r} not in {msg!r}"
    assert isinstance(info.value, AoiDesError)
    assert isinstance(info.value, ValueError)


def test_unknown_key_error_carries_field_and_reason() -> None:
    with pytest.raises(UnknownKeyError) as info:
        load_scenario("paper", {"uav.max_sped_mps": 5.0})
    e = info.value
    assert e.field == "uav.max_sped_mps"
    assert "did you mean 'uav.max_speed_mps'" in e.reason


def test_unknown_key_without_a_close_match_lists_the_valid_keys() -> None:
    with pytest.raises(UnknownKeyError, match=r"valid: .*p_th"):
        load_scenario("paper", {"sensing.zzzzzzzz": 1.0})


def test_scenario_error_fields() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper", {"uav.max_speed_mps": -3})
    assert (info.value.field, info.value.value, info.value.reason) == (
        "uav.max_speed_mps", -3.0, "must be > 0")


def test_unreachable_gamma_th_states_the_best_snr_and_where(paper: Scenario) -> None:
    best, where = best_snr_in_envelope(paper)
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper", {"radio.snr_threshold_db": best + 1.0})
    msg = str(info.value)
    assert f"{best:.2f} dB" in msg
    assert f"({where[0]:.1f}, {where[1]:.1f}, {where[2]:.1f}) m" in msg
    # Just below the best SNR is accepted: the check is not conservative.
    sc = load_scenario("paper", {"radio.snr_threshold_db": best - 0.01})
    assert sc.radio.snr_threshold_db == pytest.approx(best - 0.01)


def test_best_snr_in_envelope_is_not_beaten_by_a_dense_grid(paper: Scenario) -> None:
    # Independent search: a dense (r, z) grid over the envelope outside the
    # minimum-separation sphere (the mean SNR depends on r and z only).
    from aoi_des.config.link import snr_db_at

    best, where = best_snr_in_envelope(paper)
    r = np.linspace(0.0, 60.0, 601)
    z = np.linspace(paper.uav.min_height_m, paper.uav.max_height_m, 751)
    rr, zz = np.meshgrid(r, z, indexing="ij")
    pts = np.stack([rr, np.zeros_like(rr), zz], axis=-1).reshape(-1, 3)
    pts = pts[np.linalg.norm(pts - paper.bs_position_m, axis=1) >= paper.bs.min_separation_m]
    grid_best = float(np.max(snr_db_at(paper, pts)))
    assert best >= grid_best - 1e-6
    assert float(snr_db_at(paper, where)) == pytest.approx(best, abs=1e-9)
    assert np.linalg.norm(where - paper.bs_position_m) >= paper.bs.min_separation_m - 1e-9
    assert paper.uav.min_height_m <= where[2] <= paper.uav.max_height_m


def test_best_snr_is_remembered_by_its_inputs_only(paper: Scenario) -> None:
    from aoi_des import caches
    from aoi_des.config import scenario as scenario_module

    memory = caches.cache("config.scenario.best_snr")
    caches.clear(["config.scenario.best_snr"])
    best, where = best_snr_in_envelope(paper)
    fresh = scenario_module._best_snr_search(paper, float(np.max(np.linalg.norm(
        np.vstack([paper.task_positions_m[:, :2], np.asarray(paper.uav.start_m)[None, :2]])
        - paper.bs_position_m[None, :2], axis=1))) + 1.0)
    assert (best, where.tolist()) == (fresh[0], fresh[1].tolist())
    where[0] = -1.0  # the caller's copy: the memory keeps its own
    # Another horizon: the same search, remembered.
    longer = load_scenario("paper", {"timing.horizon_slots": 2 * paper.horizon_slots})
    assert best_snr_in_envelope(longer)[0] == best and len(memory) == 1
    assert best_snr_in_envelope(longer)[1].tolist() == fresh[1].tolist()
    # Another transmit power: its own search and its own value.
    louder = load_scenario("paper", {"radio.tx_power_dbm": paper.radio.tx_power_dbm + 3.0})
    assert best_snr_in_envelope(louder)[0] == pytest.approx(best + 3.0, abs=1e-9)
    assert len(memory) == 2


def test_uma_av_h_min_below_range_names_the_height_field() -> None:
    with pytest.raises(ScenarioError, match=r"^uav\.min_height_m = 20\.0"):
        load_scenario("uma_av", {"uav.min_height_m": 20.0})


def test_uma_av_h_min_at_the_lower_bound_is_rejected_and_above_accepted() -> None:
    # TR 36.777: 22.5 m < h_UT (open bound).
    with pytest.raises(ScenarioError, match=r"22\.5 m < h_UT"):
        load_scenario("uma_av", {"uav.min_height_m": 22.5})
    assert load_scenario("uma_av", {"uav.min_height_m": 23.0}).uav.min_height_m == 23.0


def test_bad_documents_through_scenario_from_dict(paper: Scenario) -> None:
    doc = paper.to_dict()
    with pytest.raises(ScenarioError, match=r"^timing = 5: must be a table"):
        scenario_from_dict({**doc, "timing": 5})
    with pytest.raises(ScenarioError, match=r"^tasks = .*must be an array of tables"):
        scenario_from_dict({**doc, "tasks": {"position_m": [1.0, 2.0]}})
    with pytest.raises(ScenarioError, match=r"^tasks\[0\] = 3: must be a table"):
        scenario_from_dict({**doc, "tasks": [3]})
    with pytest.raises(ScenarioError, match=r"^tasks\[0\]\.position_m = None: is required"):
        scenario_from_dict({**doc, "tasks": [{"name": "x"}]})
    with pytest.raises(ScenarioError, match=r"^name = 3: must be a string"):
        scenario_from_dict({**doc, "name": 3})
    with pytest.raises(ScenarioError, match=r"^channel\.model = 'foo': must be one of"):
        scenario_from_dict({**doc, "channel": {**doc["channel"], "model": "foo"}})


def test_dataclass_constructors_validate() -> None:
    with pytest.raises(ScenarioError, match=r"^timing\.slot_s = nan"):
        Timing(slot_s=float("nan"))
    with pytest.raises(ScenarioError, match=r"^uav\.min_height_m = 150"):
        Uav(min_height_m=150.0)
    with pytest.raises(ScenarioError, match=r"^sensing\.p_th = 1"):
        Sensing(p_th=1.0)
    with pytest.raises(ScenarioError, match=r"^tasks = \[\]"):
        Scenario(name="x", tasks=())
    with pytest.raises(ScenarioError, match=r"^tasks\[1\]\.position_m = \[1\.0, 2\.0\]"):
        Scenario(name="x", tasks=(Task((1.0, 2.0)), Task((1.0, 2.0))))


def test_a_5_km_task_is_accepted_by_the_al_hourani_model() -> None:
    # The Al-Hourani model has no distance limit (only d > 0): the paper
    # scenario accepts a far task. Recorded here because the 3GPP models
    # reject the same file (see the "uma-av-task-5-km" bad case).
    src = (bundled_dir() / "paper.toml").read_text()
    doc = __import__("tomllib").loads(src)
    doc["tasks"][4]["position_m"] = [5000.0, 0.0]
    assert scenario_from_dict(doc).tasks[4].position_m == (5000.0, 0.0)


def test_integer_task_positions_become_floats(tmp_path: Path) -> None:
    text = (bundled_dir() / "paper.toml").read_text().replace(
        "position_m = [150.0, 80.0]", "position_m = [150, 80]", 1)
    p = tmp_path / "ints.toml"
    p.write_text(text)
    sc = load_scenario(p)
    assert sc.tasks[0].position_m == (150.0, 80.0)
    assert all(isinstance(v, float) for v in sc.tasks[0].position_m)


def test_load_by_path_and_by_str(tmp_path: Path) -> None:
    p = tmp_path / "copy.toml"
    shutil.copy(bundled_dir() / "paper.toml", p)
    a, b = load_scenario(p), load_scenario(str(p))
    assert a == b
    assert a.name == "paper"  # the file's own name, not the file name


# --------------------------------------------------------------------------- #
# Metadata: source, overrides, digest
# --------------------------------------------------------------------------- #
def test_loader_records_the_source_and_the_overrides_in_order(tmp_path: Path) -> None:
    sc = load_scenario("paper", {"sensing.p_th": 0.999, "timing.horizon_slots": 8000})
    assert sc.source == "paper"
    assert sc.overrides == (("sensing.p_th", 0.999), ("timing.horizon_slots", 8000))
    again = sc.with_overrides({"radio.snr_threshold_db": 12.0})
    assert again.source == "paper"
    assert again.overrides == (*sc.overrides, ("radio.snr_threshold_db", 12.0))
    f = tmp_path / "mine.toml"
    f.write_text((bundled_dir() / "paper.toml").read_text())
    assert load_scenario(f).source == str(f)
    assert scenario_from_dict(sc.to_dict()).source == "<dict>"


def test_metadata_takes_no_part_in_equality_nor_in_to_dict(paper: Scenario) -> None:
    same = load_scenario("paper", {"sensing.p_th": paper.sensing.p_th})
    assert same.overrides and same == paper and hash(same) == hash(paper)
    assert same.to_dict() == paper.to_dict()
    assert "source" not in paper.to_dict() and "overrides" not in paper.to_dict()


def test_digest_is_the_sha256_of_the_canonical_json_of_to_dict(paper: Scenario) -> None:
    text = json.dumps(paper.to_dict(), sort_keys=True, separators=(",", ":"))
    assert paper.digest() == hashlib.sha256(text.encode()).hexdigest()
    assert len(paper.digest()) == 64
    # Equal parameters, equal digest, whatever the route; any change, another.
    assert load_scenario("paper", {"sensing.p_th": paper.sensing.p_th}).digest() == \
        paper.digest()
    assert paper.with_overrides({"sensing.p_th": 0.999}).digest() != paper.digest()


def test_hash_is_the_fields_hash_computed_once(paper: Scenario) -> None:
    # The dataclass hash (of the compared fields), kept after the first call and not
    # pickled: string hashes differ between processes.
    fields = tuple(getattr(paper, f.name) for f in dataclasses.fields(paper) if f.compare)
    assert hash(paper) == hash(fields) == hash(paper)
    back = pickle.loads(pickle.dumps(paper))
    assert "_hash" not in back.__dict__ and hash(back) == hash(paper) and back == paper
    other = paper.with_overrides({"sensing.p_th": 0.999})
    assert other != paper and {paper: 1, other: 2}[other] == 2


def test_metadata_survives_pickling(paper: Scenario) -> None:
    sc = paper.with_overrides({"sensing.p_th": 0.999})
    back = pickle.loads(pickle.dumps(sc))
    assert back == sc and back.source == sc.source and back.overrides == sc.overrides
