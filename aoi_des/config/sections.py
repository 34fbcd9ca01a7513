"""Scenario sections: frozen, validated dataclasses, one per concern.

:class:`Timing`, :class:`BaseStation`, :class:`Uav`, :class:`Sensing`,
:class:`Radio`, :class:`Channel`, :class:`Task`, the options of the
planner (:class:`Planner`) and of the simulated link (:class:`Link`), and
where the tasks are (:class:`Layout`). A
:class:`~aoi_des.config.scenario.Scenario` gathers one of each (and the task
list); :data:`SECTIONS` maps the file's table names to the classes, so that
the dotted names of the fields (``"sensing.p_th"``) are both the file format
and the override keys.

Every constructor validates its values and raises
:class:`~aoi_des.errors.ScenarioError` naming the dotted field and the value.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from aoi_des.errors import ScenarioError
from aoi_des.model.channel import ENVIRONMENT_NAMES, MODEL_NAMES
from aoi_des.model.layout import LAYOUT_FAMILIES as RANDOM_LAYOUTS
from aoi_des.model.layout import LayoutSpec

CHANNEL_MODELS = MODEL_NAMES
"""Values of ``channel.model`` (the names of :func:`aoi_des.model.channel.make_channel`)."""

ENVIRONMENTS = ENVIRONMENT_NAMES
"""Values of ``channel.environment``."""

CYCLE_METHODS = ("paper", "threshold", "brute-force")
"""Values of ``planner.cycle_method`` (the optimizers of :mod:`aoi_des.planning.cycle`)."""

DP_REWARDS = ("exact", "approx")
"""Values of ``planner.dp_reward``."""

DP_MODELS = ("reference", "pairwise")
"""Values of ``planner.dp_model`` (the cycle models of :mod:`aoi_des.planning.dp`)."""


_Check = Callable[[str, Any], None]
"""A check of one field: ``check(dotted_name, value)`` raises ScenarioError or returns."""


def _finite(fld: str, value: float) -> None:
    if not math.isfinite(value):
        raise ScenarioError(fld, value, "must be a finite number")


def _positive(fld: str, value: float) -> None:
    _finite(fld, value)
    if value <= 0:
        raise ScenarioError(fld, value, "must be > 0")


def _non_negative(fld: str, value: float) -> None:
    _finite(fld, value)
    if value < 0:
        raise ScenarioError(fld, value, "must be >= 0")


def _open_unit(fld: str, value: float) -> None:
    _finite(fld, value)
    if not 0.0 < value < 1.0:
        raise ScenarioError(fld, value, "must be in (0, 1)")


def _at_least(minimum: int) -> _Check:
    """The check of an integer count ``>= minimum`` (no finiteness test: ints are finite)."""
    def check(fld: str, value: int) -> None:
        if value < minimum:
            raise ScenarioError(fld, value, f"must be >= {minimum}")
    return check


def _one_of(choices: tuple[str, ...]) -> _Check:
    def check(fld: str, value: str) -> None:
        if value not in choices:
            raise ScenarioError(fld, value, f"must be one of {', '.join(choices)}")
    return check


def check_vector(fld: str, value: tuple[float, ...], n: int) -> None:
    """Raise ScenarioError unless ``value`` has ``n`` finite components."""
    if len(value) != n:
        raise ScenarioError(fld, list(value), f"must have {n} components")
    for v in value:
        if not math.isfinite(v):
            raise ScenarioError(fld, list(value), "components must be finite numbers")


def _antenna_position(fld: str, value: tuple[float, ...]) -> None:
    check_vector(fld, value, 3)
    if value[2] < 0:
        raise ScenarioError(fld, list(value), "height must be >= 0")


class _Section:
    """Base of the validated sections: runs the table ``_checks`` after construction.

    ``_checks`` lists ``(field, check)`` pairs in the order the fields are
    checked, so that the first bad field is the one reported; a section with
    checks that relate several fields adds them in its own ``__post_init__``
    after calling this one.
    """

    _table: ClassVar[str]
    _checks: ClassVar[tuple[tuple[str, _Check], ...]] = ()

    def __post_init__(self) -> None:
        for name, check in self._checks:
            check(f"{self._table}.{name}", getattr(self, name))


@dataclass(frozen=True)
class Timing(_Section):
    """Slotted time (Section II-A; Table I).

    Attributes
    ----------
    slot_s : float
        Slot length [s] (Table I: 10 ms).
    horizon_slots : int
        Horizon ``T`` [slots]; the AoI is summed over t = 1..T.
    initial_age_slots : int
        ``A_n(0)`` [slots] (the paper: 0).
    """

    slot_s: float = 0.01
    horizon_slots: int = 30_000
    initial_age_slots: int = 0

    _table = "timing"
    _checks = (("slot_s", _positive), ("horizon_slots", _at_least(1)),
               ("initial_age_slots", _at_least(0)))


@dataclass(frozen=True)
class BaseStation(_Section):
    """The BS antenna at ``(0, 0, H)`` (Section II-A).

    Attributes
    ----------
    position_m : tuple of 3 floats
        Antenna position [m].
    min_separation_m : float
        Smallest UAV-antenna distance the planner allows [m]. The paper's
        ``H`` equals ``h_min``, so without it the UAV could reach the antenna,
        where the pathloss diverges; not in the paper.
    feedback_delay_slots : int
        Slots between an update's delivery and the arrival of the BS's
        verdict on it (success or failure of its sensing) at the UAV [slots];
        read by the closed-loop policies only (:mod:`aoi_des.planning.feedback`).
        The paper's BS verifies each update (footnote 1) but does not say when
        the UAV learns the result; 0: at the delivery.
    """

    position_m: tuple[float, float, float] = (0.0, 0.0, 25.0)
    min_separation_m: float = 10.0
    feedback_delay_slots: int = 0

    _table = "bs"
    _checks = (("position_m", _antenna_position), ("min_separation_m", _positive),
               ("feedback_delay_slots", _at_least(0)))


@dataclass(frozen=True)
class Uav(_Section):
    """UAV kinematics, eq. (1): ``||v|| <= v_max``, ``h_min <= z <= h_max``.

    Attributes
    ----------
    max_speed_mps : float
        ``v_max`` [m/s] (Table I: 20).
    min_height_m, max_height_m : float
        ``h_min``, ``h_max`` [m] (Table I: 25, 100).
    start_m : tuple of 3 floats
        Position at t = 0 [m].
    """

    max_speed_mps: float = 20.0
    min_height_m: float = 25.0
    max_height_m: float = 100.0
    start_m: tuple[float, float, float] = (0.0, 0.0, 100.0)

    _table = "uav"
    _checks = (("max_speed_mps", _positive), ("min_height_m", _positive),
               ("max_height_m", _positive))

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.min_height_m > self.max_height_m:
            raise ScenarioError(
                "uav.min_height_m",
                self.min_height_m,
                f"must be <= uav.max_height_m = {self.max_height_m}",
            )
        check_vector("uav.start_m", self.start_m, 3)
        z = self.start_m[2]
        if not self.min_height_m <= z <= self.max_height_m:
            raise ScenarioError(
                "uav.start_m",
                list(self.start_m),
                f"height must be in [uav.min_height_m, uav.max_height_m] = "
                f"[{self.min_height_m}, {self.max_height_m}]",
            )


@dataclass(frozen=True)
class Sensing(_Section):
    """Probabilistic sensing, eqs. (2)-(4).

    Attributes
    ----------
    xi_per_m : float
        ``xi`` [1/m] in ``p = exp(-xi d)`` (Table I: 0.01).
    attempt_slots : int
        ``t0`` [slots] per attempt (Table I: 2).
    data_per_attempt_bits : float
        Data produced by one attempt, ``R_s t0`` [bit] (Table I: 20 Mb).
    p_th : float
        Threshold on the update success probability, in (0, 1).
    """

    xi_per_m: float = 0.01
    attempt_slots: int = 2
    data_per_attempt_bits: float = 20e6
    p_th: float = 0.99

    _table = "sensing"
    _checks = (("xi_per_m", _non_negative), ("attempt_slots", _at_least(1)),
               ("data_per_attempt_bits", _positive), ("p_th", _open_unit))


@dataclass(frozen=True)
class Radio(_Section):
    """Uplink radio (Section II-C, eqs. (6)-(8)).

    Attributes
    ----------
    carrier_hz : float
        Carrier frequency ``f`` [Hz].
    bandwidth_hz : float
        Subchannel bandwidth ``W_B`` [Hz] (Table I: 1 MHz).
    tx_power_dbm : float
        UAV transmit power ``P_T`` [dBm].
    noise_dbm : float
        Noise power ``sigma^2`` over the subchannel [dBm].
    snr_threshold_db : float
        ``gamma_th`` [dB]; a slot carries data only when ``SNR >= gamma_th`` (eq. (8)).
    """

    carrier_hz: float = 1e9
    bandwidth_hz: float = 1e6
    tx_power_dbm: float = 23.0
    noise_dbm: float = -96.0
    snr_threshold_db: float = 10.0

    _table = "radio"
    _checks = (("carrier_hz", _positive), ("bandwidth_hz", _positive),
               ("tx_power_dbm", _finite), ("noise_dbm", _finite), ("snr_threshold_db", _finite))


@dataclass(frozen=True)
class Channel(_Section):
    """Air-to-ground channel model selection.

    Attributes
    ----------
    model : str
        ``"al-hourani"`` (the paper, Al-Hourani et al. 2014) or one of the
        3GPP TR 36.777 aerial-UE models ``"3gpp-uma-av"``, ``"3gpp-umi-av"``,
        ``"3gpp-rma-av"``.
    environment : str
        For ``al-hourani``: ``"custom"`` (use ``a``, ``b``, ``eta_*``) or a
        preset (``suburban``, ``urban``, ``dense-urban``, ``highrise``) whose
        values replace them.
    a, b : float
        Environment parameters of the LoS probability (elevation in degrees).
    eta_los_db, eta_nlos_db : float
        Excess pathloss of LoS and NLoS links [dB].
    """

    model: str = "al-hourani"
    environment: str = "custom"
    a: float = 12.0
    b: float = 0.135
    eta_los_db: float = 1.0
    eta_nlos_db: float = 20.0

    _table = "channel"
    _checks = (("model", _one_of(CHANNEL_MODELS)), ("environment", _one_of(ENVIRONMENTS)),
               ("a", _positive), ("b", _positive),
               ("eta_los_db", _finite), ("eta_nlos_db", _finite))


@dataclass(frozen=True)
class Task:
    """A sensing task: one ground target at ``(x_n, y_n, 0)``.

    Attributes
    ----------
    position_m : tuple of 2 floats
        Target position on the ground [m].
    name : str
        Label used in tables and plots (default ``"task<i>"``).
    uav : str
        The UAV of a fleet that serves the task (a ``[[uavs]]`` name); empty:
        the fleet's assignment rule chooses (:class:`Fleet`).
    """

    position_m: tuple[float, float]
    name: str = ""
    uav: str = ""


@dataclass(frozen=True)
class UavSpec:
    """One UAV of a fleet (a ``[[uavs]]`` table): its name, start and envelope.

    The kinematics not given are those of the ``[uav]`` section.

    Attributes
    ----------
    name : str
        Label of the UAV (unique).
    start_m : tuple of 3 floats
        Position at t = 0 [m].
    max_speed_mps, min_height_m, max_height_m : float or None
        Its own ``v_max`` [m/s] and height envelope [m]; None: ``[uav]``'s.
    """

    name: str
    start_m: tuple[float, float, float]
    max_speed_mps: float | None = None
    min_height_m: float | None = None
    max_height_m: float | None = None

    def kinematics(self, default: Uav) -> Uav:
        """This UAV's ``[uav]`` section (checked as one)."""
        return Uav(max_speed_mps=default.max_speed_mps if self.max_speed_mps is None
                   else self.max_speed_mps,
                   min_height_m=default.min_height_m if self.min_height_m is None
                   else self.min_height_m,
                   max_height_m=default.max_height_m if self.max_height_m is None
                   else self.max_height_m,
                   start_m=self.start_m)


@dataclass(frozen=True)
class Planner(_Section):
    """Options of the optimizer (Sections IV and V); not in the paper's Table I.

    Attributes
    ----------
    cycle_method : str
        ``"paper"``: the paper's iteration (transcendental equation for the
        flight time, enumeration of ``T_s``, transmission recomputed, repeat);
        ``"threshold"``: aoi-des's fast search that flies only as far as
        each number of attempts needs (near the brute-force optimum, see
        analysis/cycle_methods.py); ``"brute-force"``: exhaustive search of
        (flight slots, attempts).
    dp_reward : str
        Reward of a cycle in the DP: ``"exact"`` (the exact reduction of the
        expected total AoI, ``P (g - E[G]) (T - d + 1)``) or ``"approx"`` (the
        paper's AoI gain ``P (g - g_prev) (T - d + 1)``).
    dp_model : str
        The DP's cycle-duration model: ``"reference"`` (the paper's
        independence assumption: every cycle from one reference position,
        O(N T)) or ``"pairwise"`` (a cycle's duration depends on the previous
        task, whose transmission end is where it starts; O(N^2 T)).
    tolerance : float
        Stop the paper's iteration when ``G_avg`` changes by less than this
        (relative) [-].
    max_iterations : int
        Cap on the paper's iterations.
    """

    cycle_method: str = "paper"
    dp_reward: str = "exact"
    dp_model: str = "pairwise"
    tolerance: float = 1e-9
    max_iterations: int = 50

    _table = "planner"
    _checks = (("cycle_method", _one_of(CYCLE_METHODS)), ("dp_reward", _one_of(DP_REWARDS)),
               ("dp_model", _one_of(DP_MODELS)), ("tolerance", _positive),
               ("max_iterations", _at_least(1)))


@dataclass(frozen=True)
class Link(_Section):
    """Parameters of the stochastic link models of the simulator (not in the paper).

    Attributes
    ----------
    block_slots : int
        Length of a fading block [slots] over which the LoS/NLoS state (and
        the shadowing) stays constant.
    shadowing_los_db, shadowing_nlos_db : float
        Standard deviation of the log-normal shadowing [dB] of each state for
        the ``los-nlos-shadowing`` link. Defaults from 3GPP TR 36.777 Table
        B-2 (UMa-AV): LoS ``4.64 exp(-0.0066 h_UT)`` dB, about 4 dB at
        25-50 m, NLoS 6 dB.
    """

    block_slots: int = 10
    shadowing_los_db: float = 4.0
    shadowing_nlos_db: float = 6.0

    _table = "link"
    _checks = (("block_slots", _at_least(1)), ("shadowing_los_db", _non_negative),
               ("shadowing_nlos_db", _non_negative))


LAYOUT_FAMILIES = ("file", *RANDOM_LAYOUTS)
"""Values of ``layout.family``: ``"file"`` (the ``[[tasks]]`` list) or a random family."""


@dataclass(frozen=True)
class Layout(LayoutSpec, _Section):
    """Where the tasks are: the scenario's ``[[tasks]]`` list, or a seeded random layout.

    The paper does not give its task positions; a random family
    (:mod:`aoi_des.model.layout`) draws ``n_tasks`` positions around the
    BS's ground point from ``numpy.random.default_rng(SeedSequence(seed))``,
    and they *replace* the ``[[tasks]]`` list (named A, B, C, ... in drawing
    order; ``t<i>`` beyond 26). So a campaign can sweep ``layout.seed`` on
    the paper scenario, and ``--set layout.family=spread --set layout.seed=3``
    gives one layout; the drawn positions are in the resolved scenario
    (``aoi-des scenario show``, and each campaign point's stored scenario).

    The section *is* the generator's parameters
    (:class:`aoi_des.model.layout.LayoutSpec`: the family parameters and
    their meaning come from there), with the scenario file's defaults and
    the seed.

    Attributes
    ----------
    family : str
        ``"file"`` (default: the ``[[tasks]]`` list as given), ``"spread"``,
        ``"clustered"``, ``"near-far"`` or ``"line"``.
    n_tasks : int
        Number of tasks of a random family (>= 1); the paper's N = 5 (Table I).
    r_min_m, r_max_m : float
        Radii of the annulus around the BS that holds the tasks [m]; default
        50-500 m, the paper scenario's tasks lie 170-422 m from the BS.
    min_spacing_m : float
        Least distance between two tasks [m] (>= 0).
    seed : int
        Seed of the layout's stream (>= 0).
    """

    family: str = "file"
    n_tasks: int = 5
    r_min_m: float = 50.0
    r_max_m: float = 500.0
    min_spacing_m: float = 20.0
    seed: int = 0

    _table = "layout"
    _checks = (("family", _one_of(LAYOUT_FAMILIES)), ("seed", _at_least(0)),
               ("n_tasks", _at_least(1)), ("r_min_m", _non_negative), ("r_max_m", _positive),
               ("min_spacing_m", _non_negative), ("cluster_radius_m", _positive),
               ("near_radius_m", _positive), ("far_tasks", _at_least(1)),
               ("line_width_m", _non_negative))

    @property
    def random(self) -> bool:
        """Whether the tasks are drawn (any family but ``"file"``)."""
        return self.family != "file"


ASSIGNMENTS = ("nearest", "balanced", "file")
"""How a fleet's tasks are assigned to its UAVs (:class:`Fleet`)."""
ACCESS_MODELS = ("dedicated", "queue", "shared")
"""How a fleet's UAVs share the BS's uplink subchannels (:class:`Fleet`)."""
BS_RULES = ("fcfs", "age")
"""In what order the BS serves UAVs waiting for a subchannel (:class:`Fleet`)."""
WAIT_MODES = ("hover",)
"""What a UAV does while it waits for a subchannel (:class:`Fleet`)."""
FLEET_PLANNING = ("independent", "aware")
"""How a fleet's UAVs plan their cycles (:class:`Fleet`)."""


@dataclass(frozen=True)
class Fleet(_Section):
    """Many UAVs in one cell: their number, the tasks they serve, the BS's uplink.

    The paper's system is one UAV on a dedicated subchannel ("the UAV is
    assigned to a dedicated subchannel in the system, and thus, there is no
    interference", Section II-C): the defaults. A fleet's UAVs are the
    ``[[uavs]]`` tables, or ``size`` UAVs placed evenly on a circle of
    ``start_radius_m`` around the BS's ground point at the height of
    ``[uav].start_m`` (the first at angle 0; ``size = 1`` is ``[uav]`` itself).
    Each UAV serves the tasks assigned to it; every task is served by one.

    Attributes
    ----------
    size : int
        UAVs when the scenario has no ``[[uavs]]`` tables (>= 1).
    start_radius_m : float
        Radius of the circle of their starts [m] (0: all at ``[uav].start_m``).
    assignment : {"nearest", "balanced", "file"}
        A task that names no UAV (``[[tasks]] uav = "..."``) goes to the UAV
        whose start is nearest (``nearest``), or to the nearest UAV that has
        fewer than ``ceil(N / K)`` tasks, pairs taken by increasing distance
        (``balanced``); ``file``: every task must name its UAV.
    subchannels : int
        ``M``: orthogonal uplink subchannels of the BS for the fleet (>= 1),
        each of ``radio.bandwidth_hz``.
    access : {"dedicated", "queue", "shared"}
        ``dedicated``: every UAV has its own subchannel (the paper's
        assumption: the UAVs are K independent copies of the paper's system);
        ``queue``: a UAV ready to upload waits until one of the ``M``
        subchannels is free; ``shared``: UAV ``k`` transmits on subchannel
        ``k mod M`` as soon as its sensing ends, at once with the others
        there, at the SINR of their mutual interference (nothing in a slot
        whose SINR is below ``gamma_th``; :mod:`aoi_des.planning.fleet`),
        under the ``mean`` link.
    bs_rule : {"fcfs", "age"}
        ``queue``: who gets a subchannel that frees: the first to ask
        (``fcfs``), or the update with the largest expected reduction of its
        task's total AoI (``age``); ties by the UAV's index.
    wait : {"hover"}
        What a waiting UAV does: hover where its sensing ended (its upload
        flight then starts when it gets a subchannel).
    planning : {"independent", "aware"}
        ``independent``: each UAV plans its tasks as the paper's UAV would,
        under the dedicated-subchannel assumption, and the plans are flown
        under ``access`` (:mod:`aoi_des.planning.fleet`); ``aware``
        (``queue`` access): the UAVs' cycles are planned around the
        subchannel time the others reserve, so that no upload ever waits
        (:mod:`aoi_des.planning.contention`).
    """

    size: int = 1
    start_radius_m: float = 0.0
    assignment: str = "nearest"
    subchannels: int = 1
    access: str = "dedicated"
    bs_rule: str = "fcfs"
    wait: str = "hover"
    planning: str = "independent"

    _table = "fleet"
    _checks = (("size", _at_least(1)), ("start_radius_m", _non_negative),
               ("assignment", _one_of(ASSIGNMENTS)), ("subchannels", _at_least(1)),
               ("access", _one_of(ACCESS_MODELS)), ("bs_rule", _one_of(BS_RULES)),
               ("wait", _one_of(WAIT_MODES)), ("planning", _one_of(FLEET_PLANNING)))


#: The paper's symbols (Table I and Sections II-III), as a user may type them, and the
#: scenario key that holds each, with a note: a mistyped key that is a symbol is answered
#: with its key.
PAPER_SYMBOLS: dict[str, tuple[str, str]] = {
    "gamma_th": ("radio.snr_threshold_db", "the paper's SNR threshold gamma_th, in dB"),
    "snr_th": ("radio.snr_threshold_db", "the SNR threshold gamma_th, in dB"),
    "p_th": ("sensing.p_th", "the success-probability threshold p_th of an update, eq. (4)"),
    "xi": ("sensing.xi_per_m", "the sensing decay xi of p = exp(-xi d), eq. (2), per metre"),
    "t0": ("sensing.attempt_slots", "t0, the slots of one sensing attempt"),
    "t_0": ("sensing.attempt_slots", "t0, the slots of one sensing attempt"),
    "omega": ("sensing.p_th", "the attempts omega of a cycle are chosen by the planner so that "
                              "the update's success probability reaches p_th, eq. (4)"),
    "r_s": ("sensing.data_per_attempt_bits", "R_s, the data of one attempt, in bits"),
    "v_max": ("uav.max_speed_mps", "v_max, the UAV's largest speed, in m/s"),
    "h_min": ("uav.min_height_m", "h_min, the lowest height of the flight envelope, in m"),
    "h_max": ("uav.max_height_m", "h_max, the highest height of the flight envelope, in m"),
    "w_b": ("radio.bandwidth_hz", "W_B, the bandwidth of the UAV's subchannel, in Hz"),
    "p_t": ("radio.tx_power_dbm", "P_T, the UAV's transmit power, in dBm"),
    "sigma2": ("radio.noise_dbm", "the noise power sigma^2, in dBm"),
    "f_c": ("radio.carrier_hz", "the carrier frequency, in Hz"),
    "eta_los": ("channel.eta_los_db", "eta_LoS, the excess LoS loss, in dB"),
    "eta_nlos": ("channel.eta_nlos_db", "eta_NLoS, the excess NLoS loss, in dB"),
    "t": ("timing.horizon_slots", "T, the horizon, in slots"),
    "horizon": ("timing.horizon_slots", "T, the horizon, in slots"),
    "n": ("layout.n_tasks", "N, the number of tasks of a random layout (a file's tasks are "
                            "its [[tasks]] tables)"),
    "h": ("bs.position_m", "the antenna height H is the third coordinate of bs.position_m"),
    "k": ("fleet.size", "K, the number of UAVs of a fleet (or its [[uavs]] tables)"),
    "m": ("fleet.subchannels", "M, the BS's uplink subchannels for the fleet"),
    # The BS's subchannels are set in [fleet], beside the access model that uses them.
    "subchannels": ("fleet.subchannels", "M, the BS's uplink subchannels, is set with the "
                                         "fleet's access model"),
}

SECTIONS: dict[str, type] = {
    "timing": Timing,
    "bs": BaseStation,
    "uav": Uav,
    "sensing": Sensing,
    "radio": Radio,
    "channel": Channel,
    "planner": Planner,
    "link": Link,
    "layout": Layout,
    "fleet": Fleet,
}


__all__ = [
    "ACCESS_MODELS",
    "ASSIGNMENTS",
    "BS_RULES",
    "CHANNEL_MODELS",
    "CYCLE_METHODS",
    "DP_MODELS",
    "DP_REWARDS",
    "ENVIRONMENTS",
    "FLEET_PLANNING",
    "LAYOUT_FAMILIES",
    "PAPER_SYMBOLS",
    "SECTIONS",
    "WAIT_MODES",
    "BaseStation",
    "Channel",
    "Fleet",
    "Layout",
    "Link",
    "Planner",
    "Radio",
    "Sensing",
    "Task",
    "Timing",
    "Uav",
    "UavSpec",
    "check_vector",
]
