"""Reading scenario files: TOML parsing, schema checks, overrides, bundled scenarios.

This is the one module of the package that reads files. It turns a TOML
document (or a nested dict) into a validated :class:`~aoi_des.scenario.Scenario`:

* unknown sections and keys are rejected, with the closest valid key suggested;
* values must have the field's type (no silent conversion of strings or
  booleans), be finite, and pass the dataclasses' own checks;
* cross-field checks: duplicate tasks, positions inside the channel model's
  validity range, and a ``gamma_th`` that some point of the flight envelope
  reaches.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import typing
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from aoi_des.errors import ScenarioError, UnknownKeyError
from aoi_des.config.scenario import SECTIONS, Scenario, Task

DEFAULT_SCENARIO = "paper"
TOP_LEVEL_KEYS = ("name", "description", *SECTIONS, "tasks")
TASK_KEYS = ("position_m", "name")


def bundled_dir() -> Path:
    """Folder of the bundled scenario and campaign files.

    Installed wheels carry them in ``aoi_des/scenarios``; in a source checkout
    (editable install) they are the repository's ``scenarios/`` folder.
    """
    pkg = resources.files("aoi_des") / "scenarios"
    p = Path(str(pkg))
    if p.is_dir():
        return p
    return Path(__file__).resolve().parents[2] / "scenarios"


def bundled_documents() -> list[tuple[str, dict[str, Any]]]:
    """(name, parsed document) of every readable bundled TOML file, sorted by name."""
    out = []
    for f in sorted(bundled_dir().glob("*.toml")):
        try:
            out.append((f.stem, tomllib.loads(f.read_text())))
        except (OSError, tomllib.TOMLDecodeError):
            continue
    return out


def bundled_names() -> list[str]:
    """Names of the bundled scenarios (TOML files with a ``[[tasks]]`` table)."""
    return [name for name, doc in bundled_documents() if "tasks" in doc]


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; a missing file or a syntax error is a one-line ScenarioError."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ScenarioError("file", str(path), "no such file") from None
    except OSError as e:
        raise ScenarioError("file", str(path), f"cannot be read ({e.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError("file", str(path), f"TOML syntax error: {e}") from None


def resolve_source(source: str | Path | None) -> tuple[dict[str, Any], str]:
    """Read a scenario given as a path or as a bundled name (None: the default)."""
    if source is None:
        source = DEFAULT_SCENARIO
    p = Path(source)
    if p.suffix == ".toml" or p.exists() or "/" in str(source):
        return read_toml(p), str(p)
    f = bundled_dir() / f"{source}.toml"
    if not f.exists():
        names = bundled_names()
        hint = difflib.get_close_matches(str(source), names, n=1)
        msg = f"no such bundled scenario (bundled: {', '.join(names)})"
        if hint:
            msg += f"; did you mean {hint[0]!r}?"
        raise ScenarioError("scenario", str(source), msg)
    doc = read_toml(f)
    if "tasks" not in doc and ("grid" in doc or "policies" in doc):
        raise ScenarioError("scenario", str(source),
                            "is a bundled campaign, not a scenario: run it with "
                            f"'aoi-des campaign run {source} --store FILE'")
    return doc, str(source)


def _unknown(fld: str, key: str, valid: typing.Iterable[str]) -> ScenarioError:
    valid = list(valid)
    hint = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
    prefix = fld[: len(fld) - len(key)] if fld.endswith(key) else ""
    return UnknownKeyError(fld, prefix + hint[0] if hint else None, valid)


def _coerce(fld: str, value: Any, tp: Any) -> Any:
    """Check ``value`` against the annotated type ``tp`` (no silent conversions)."""
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(fld, value, "must be a number")
        if not math.isfinite(value):
            raise ScenarioError(fld, value, "must be a finite number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(fld, value, "must be an integer")
        return int(value)
    if tp is str:
        if not isinstance(value, str):
            raise ScenarioError(fld, value, "must be a string")
        return value
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple) or len(value) != len(args):
            raise ScenarioError(fld, value, f"must be a list of {len(args)} numbers")
        return tuple(_coerce(fld, v, a) for v, a in zip(value, args, strict=True))
    raise TypeError(f"unsupported field type {tp!r}")  # pragma: no cover


def _set_dotted(doc: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    if parts[0] == "tasks" and len(parts) > 1:
        raise ScenarioError("overrides", key, "tasks cannot be overridden one by one; "
                            "give the whole list with the key 'tasks'")
    if len(parts) == 1:
        if parts[0] not in TOP_LEVEL_KEYS:
            raise _unknown(key, key, TOP_LEVEL_KEYS)
        doc[parts[0]] = value
        return
    if len(parts) != 2:
        raise ScenarioError(key, value, "override keys have the form section.key")
    sec, name = parts
    if sec not in SECTIONS:
        hint = difflib.get_close_matches(sec, list(SECTIONS), n=1, cutoff=0.5)
        raise UnknownKeyError(key, f"{hint[0]}.{name}" if hint else None, list(SECTIONS))
    fields = [f.name for f in dataclasses.fields(SECTIONS[sec])]
    if name not in fields:
        raise _unknown(key, name, fields)
    doc.setdefault(sec, {})
    if not isinstance(doc[sec], dict):
        raise ScenarioError(sec, doc[sec], "must be a table")
    doc[sec][name] = value


def scenario_from_dict(
    doc: Mapping[str, Any],
    overrides: Mapping[str, Any] | None = None,
    source: str = "<dict>",
    check_reachability: bool = True,
) -> Scenario:
    """Build and validate a Scenario from a nested dict in the file layout.

    Parameters
    ----------
    doc : mapping
        Parsed TOML document.
    overrides : mapping of str to value, optional
        Dotted keys (``{"radio.snr_threshold_db": 20}``) applied on top.
    source : str
        Where the document came from (used as default name).
    check_reachability : bool
        Run the ``gamma_th`` reachability check (costs a few ms).
    """
    d: dict[str, Any] = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
    for k, v in (overrides or {}).items():
        _set_dotted(d, str(k), v)
    for k in d:
        if k not in TOP_LEVEL_KEYS:
            raise _unknown(k, k, TOP_LEVEL_KEYS)
    kwargs: dict[str, Any] = {}
    for sec, cls in SECTIONS.items():
        raw = d.get(sec, {})
        if not isinstance(raw, dict):
            raise ScenarioError(sec, raw, "must be a table")
        hints = typing.get_type_hints(cls)
        names = [f.name for f in dataclasses.fields(cls)]
        vals = {}
        for key, value in raw.items():
            if key not in names:
                raise _unknown(f"{sec}.{key}", key, names)
            vals[key] = _coerce(f"{sec}.{key}", value, hints[key])
        kwargs[sec] = cls(**vals)
    raw_tasks = d.get("tasks", [])
    if not isinstance(raw_tasks, list):
        raise ScenarioError("tasks", raw_tasks, "must be an array of tables ([[tasks]])")
    tasks = []
    for i, t in enumerate(raw_tasks):
        if not isinstance(t, dict):
            raise ScenarioError(f"tasks[{i}]", t, "must be a table")
        for key in t:
            if key not in TASK_KEYS:
                raise _unknown(f"tasks[{i}].{key}", key, TASK_KEYS)
        if "position_m" not in t:
            raise ScenarioError(f"tasks[{i}].position_m", None, "is required")
        pos = _coerce(f"tasks[{i}].position_m", t["position_m"], tuple[float, float])
        name = _coerce(f"tasks[{i}].name", t.get("name", ""), str)
        tasks.append(Task(position_m=pos, name=name))
    name = _coerce("name", d.get("name", Path(source).stem), str)
    description = _coerce("description", d.get("description", ""), str)
    sc = Scenario(name=name, description=description, tasks=tuple(tasks), **kwargs)
    validate_scenario(sc, check_reachability=check_reachability)
    return sc


def validate_scenario(sc: Scenario, check_reachability: bool = True) -> None:
    """Cross-field checks: channel validity ranges and a reachable ``gamma_th``."""
    from aoi_des.model.channel import ChannelRangeError
    from aoi_des.config.link import best_snr_in_envelope

    model = sc.channel_model
    bs = sc.bs_position_m
    h0, h1 = sc.uav.min_height_m, sc.uav.max_height_m
    # The envelope's heights first (next to the antenna, at the minimum
    # separation), so that a height outside the model's range is blamed on
    # the height and not on the first task.
    checks: list[tuple[str, Any, np.ndarray]] = [
        ("uav.min_height_m", h0, np.array([bs[0] + sc.bs.min_separation_m, bs[1], h0])),
        ("uav.max_height_m", h1, np.array([bs[0] + sc.bs.min_separation_m, bs[1], h1])),
        ("uav.start_m", list(sc.uav.start_m), np.asarray(sc.uav.start_m, dtype=float)),
    ]
    for i, t in enumerate(sc.tasks):
        x, y = t.position_m
        checks.append((f"tasks[{i}].position_m", [x, y], np.array([[x, y, h0], [x, y, h1]])))
    for fld, value, pts in checks:
        try:
            model.validate(pts, bs)
        except ChannelRangeError as e:
            raise ScenarioError(fld, value, f"outside the {sc.channel.model} model's range: {e}") \
                from None
    if np.linalg.norm(np.asarray(sc.uav.start_m) - bs) < sc.bs.min_separation_m:
        raise ScenarioError("uav.start_m", list(sc.uav.start_m),
                            f"closer to the BS than bs.min_separation_m = {sc.bs.min_separation_m}")
    if check_reachability:
        best, where = best_snr_in_envelope(sc)
        if best < sc.radio.snr_threshold_db:
            raise ScenarioError(
                "radio.snr_threshold_db",
                sc.radio.snr_threshold_db,
                f"unreachable: the best mean SNR in the flight envelope is {best:.2f} dB, at "
                f"({where[0]:.1f}, {where[1]:.1f}, {where[2]:.1f}) m",
            )


def load_scenario(
    source: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> Scenario:
    """Load a validated scenario.

    Parameters
    ----------
    source : str or Path, optional
        Path to a TOML file, or the name of a bundled scenario (``"paper"``,
        ``"uma_av"``, ...). None: the default paper scenario.
    overrides : mapping, optional
        Dotted keys to values, e.g. ``{"radio.snr_threshold_db": 20}``.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        One line naming the field and the value.
    """
    doc, src = resolve_source(source)
    return scenario_from_dict(doc, overrides=overrides, source=src)


def parse_override(text: str) -> tuple[str, Any]:
    """Parse a ``KEY=VALUE`` command-line override; VALUE is a TOML value.

    Bare words that are not valid TOML are taken as strings, so
    ``--set channel.model=3gpp-uma-av`` works without quotes.
    """
    if "=" not in text:
        raise ScenarioError("--set", text, "must have the form KEY=VALUE")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value
