r"""Tests of aoi_des.planning.cycle: one update cycle (Section IV of the paper).

Kinds of test (STYLE.md):

* **brute-force cross-check**: on small instances (tasks close to the BS,
  short horizons) the paper's method (``optimize_cycle_paper``) and the
  package's fast ``optimize_cycle_threshold`` never beat the exhaustive
  search of (flight slots, attempts) (``optimize_cycle_brute_force``), whose
  optimum is in turn spot-checked against designs materialized and scored
  here; the gaps are printed;
* **closed-form theory**: the transcendental equation of the flight time,
  Remark 1 (unimodal ``G_avg`` in ``T_s``: true on the paper's scenario, but
  a counterexample is pinned below) and Proposition 2 (``T_s`` linear in
  ``-ln(1 - p_th)``);
* **exact timelines**: the slots of a materialized cycle (flight, attempts,
  transmission, delivery) and its transmission-phase constraints.

The flight-time equation
------------------------
Under the paper's linear-distance model the attempts are made at distance
``d - v x`` after a flight of ``x`` slots (``v = v_max * slot``), so with a
sensing time ``T_s`` the update succeeds with probability

.. math::  P(x) = 1 - m(x)^{(T_s - x)/t_0}, \qquad m(x) = 1 - e^{-\xi (d - v x)}.

Maximizing ``P`` is minimizing ``\phi(x) = (T_s - x) \ln m``. With
``m' = -(1 - m)\xi v`` and ``\xi v x = \ln(1 - m) + \xi d``,

.. math::  -m\,\phi'(x) = m \ln m - (1 - m)\ln(1 - m) - (1 - m)(\xi d - T_s \xi v) =: F(x),

the paper's eq. "final Ts" (``F = 0``), and ``P'(x) = m^{w - 1} F(x) / t_0``:
``F > 0`` means a longer flight still raises ``P``. The equation does not
involve ``t_0``. At ``x = T_s`` (no time left for attempts) ``F = m \ln m < 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aoi_des import Scenario
from aoi_des.config.link import snr_db_at
from aoi_des.config.sections import CYCLE_METHODS
from aoi_des.errors import ArgumentError
from aoi_des.model import geometry as geo
from aoi_des.model.sensing import attempts_needed
from aoi_des.planning import cycle as cy
from aoi_des.planning import transmission as tr
from aoi_des.planning.schedule import Cycle


# --------------------------------------------------------------------------- #
# Small instances
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class Instance:
    id: str
    tasks: tuple[tuple[float, float], ...]
    overrides: tuple[tuple[str, object], ...] = ()
    start_m: tuple[float, float, float] | None = None  # None: the scenario's start
    start_slot: int = 0
    previous_generation: float = 0.0


INSTANCES = [
    Instance("task-67m", ((60.0, 30.0),)),
    Instance("task-112m", ((100.0, -50.0),)),
    Instance("p_th=0.9", ((30.0, 0.0),), (("sensing.p_th", 0.9),)),
    Instance("gamma_th=25dB", ((80.0, 80.0),), (("radio.snr_threshold_db", 25.0),)),
    Instance("p_th=0.999", ((120.0, 0.0),), (("sensing.p_th", 0.999),
                                            ("timing.horizon_slots", 4000))),
    Instance("start-above-target", ((50.0, 50.0),), (("uav.start_m", [50.0, 50.0, 25.0]),)),
    Instance("mid-horizon", ((60.0, 30.0),), (), (-40.0, 20.0, 60.0), 1000, 400.0),
    Instance("xi=0.02", ((70.0, -20.0),), (("sensing.xi_per_m", 0.02),)),
]


@dataclass
class Solved:
    sc: Scenario
    inst: Instance
    x0: np.ndarray
    paper: cy.CycleDesign
    brute: cy.CycleDesign
    paper_cycle: Cycle
    brute_cycle: Cycle
    threshold: cy.CycleDesign
    threshold_cycle: Cycle


@pytest.fixture(scope="module")
def solved(make_scenario) -> dict[str, Solved]:  # type: ignore[no-untyped-def]
    out = {}
    for inst in INSTANCES:
        ov = {"timing.horizon_slots": 3000, **dict(inst.overrides)}
        sc = make_scenario(inst.tasks, **{k.replace(".", "__"): v for k, v in ov.items()})
        x0 = np.asarray(inst.start_m if inst.start_m else sc.uav.start_m, dtype=float)
        a = cy.optimize_cycle_paper(sc, 0, x0, inst.start_slot, inst.previous_generation)
        b = cy.optimize_cycle_brute_force(sc, 0, x0, inst.start_slot, inst.previous_generation)
        c = cy.optimize_cycle_threshold(sc, 0, x0, inst.start_slot, inst.previous_generation)
        assert a is not None and b is not None and c is not None
        out[inst.id] = Solved(sc, inst, x0, a, b,
                              cy.build_cycle(sc, 0, x0, inst.start_slot, a),
                              cy.build_cycle(sc, 0, x0, inst.start_slot, b),
                              c, cy.build_cycle(sc, 0, x0, inst.start_slot, c))
    return out


def own_average_gain(c: Cycle, previous_generation: float, horizon: int) -> float:
    """G_avg = P (g - g_prev) (T - d + 1) / (d - t), from the cycle's own slots."""
    return (c.success_probability * (c.generation_slot - previous_generation)
            * (horizon - c.delivery_slot + 1) / (c.delivery_slot - c.start_slot))


ids = [i.id for i in INSTANCES]


# --------------------------------------------------------------------------- #
# Brute-force cross-check of the paper's method
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("name", ids)
def test_paper_method_does_not_beat_brute_force(solved: dict[str, Solved], name: str) -> None:
    s = solved[name]
    gap = (s.brute.average_gain - s.paper.average_gain) / s.brute.average_gain
    print(f"\n[{name}] G_avg paper {s.paper.average_gain:.6f} (k={s.paper.flight_slots}, "
          f"w={s.paper.attempts}, iters={s.paper.iterations}) vs brute force "
          f"{s.brute.average_gain:.6f} (k={s.brute.flight_slots}, w={s.brute.attempts}): "
          f"gap {100 * gap:.3f}%")
    assert s.paper.average_gain <= s.brute.average_gain * (1 + 1e-9)
    assert gap >= -1e-9


@pytest.mark.parametrize("name", ids)
def test_threshold_method_does_not_beat_brute_force(solved: dict[str, Solved], name: str) -> None:
    # aoi-des's fast search (not the paper's): fly only as far as omega attempts need.
    s = solved[name]
    gap = (s.brute.average_gain - s.threshold.average_gain) / s.brute.average_gain
    print(f"\n[{name}] G_avg threshold {s.threshold.average_gain:.6f} "
          f"(k={s.threshold.flight_slots}, w={s.threshold.attempts}) vs brute force "
          f"{s.brute.average_gain:.6f}: gap {100 * gap:.4f}%")
    assert gap >= -1e-9


@pytest.mark.parametrize("name", ids)
def test_designs_score_what_their_cycles_do(solved: dict[str, Solved], name: str) -> None:
    # The G_avg an optimizer reports is the one of the cycle it materializes.
    s = solved[name]
    T = s.sc.horizon_slots
    for design, c in ((s.paper, s.paper_cycle), (s.brute, s.brute_cycle),
                      (s.threshold, s.threshold_cycle)):
        assert (c.flight_slots, c.attempts) == (design.flight_slots, design.attempts)
        assert c.transmission_slots == design.transmission_slots
        assert c.success_probability == pytest.approx(design.success_probability, rel=1e-14)
        assert own_average_gain(c, s.inst.previous_generation, T) == pytest.approx(
            design.average_gain, rel=1e-12)
        assert c.success_probability >= s.sc.sensing.p_th
        assert c.delivery_slot <= T


@pytest.mark.parametrize("name", ids)
def test_brute_force_optimum_is_not_beaten_by_sampled_designs(
    solved: dict[str, Solved], name: str
) -> None:
    # Independent scoring: designs around the optimum and across the flight
    # range, materialized with build_cycle and scored with own_average_gain.
    s = solved[name]
    sc, T = s.sc, s.sc.horizon_slots
    target = sc.task_positions_m[0]
    k_max = geo.max_useful_flight_slots(s.x0, target, sc.step_m, sc.uav.min_height_m,
                                        sc.uav.max_height_m)
    kb, wb = s.brute.flight_slots, s.brute.attempts
    ks = {0, k_max // 4, k_max // 2, (3 * k_max) // 4, k_max, kb - 5, kb - 1, kb + 1, kb + 5}
    best_seen = -math.inf
    for k in sorted(k for k in ks if 0 <= k <= k_max):
        pos = geo.sensing_flight(s.x0, target, k, sc.step_m, sc.uav.min_height_m,
                                 sc.uav.max_height_m)[-1]
        w_min = int(attempts_needed(geo.distance_m(pos, target), sc.sensing.xi_per_m,
                                    sc.sensing.p_th))
        for w in {w_min, w_min + 1, w_min + 2, wb - 1, wb, wb + 1}:
            if w < w_min:
                continue
            c = cy.build_cycle(sc, 0, s.x0, s.inst.start_slot,
                               cy.CycleDesign(k, w, 0.0, 0.0, 0.0))
            if c.delivery_slot > T:
                continue
            g = own_average_gain(c, s.inst.previous_generation, T)
            best_seen = max(best_seen, g)
            assert g <= s.brute.average_gain * (1 + 1e-9), (k, w, g)
    assert best_seen > 0


def test_paper_method_is_at_least_its_starting_design(solved: dict[str, Solved]) -> None:
    # Proposition 1 / the docstring: the iteration starts from "fly above the
    # target, fewest attempts there" and returns the best design seen.
    for s in solved.values():
        sc = s.sc
        target = sc.task_positions_m[0]
        k_max = geo.max_useful_flight_slots(s.x0, target, sc.step_m, sc.uav.min_height_m,
                                            sc.uav.max_height_m)
        w0 = int(attempts_needed(sc.uav.min_height_m, sc.sensing.xi_per_m, sc.sensing.p_th))
        c0 = cy.build_cycle(sc, 0, s.x0, s.inst.start_slot,
                            cy.CycleDesign(k_max, w0, 0.0, 0.0, 0.0))
        g0 = own_average_gain(c0, s.inst.previous_generation, sc.horizon_slots)
        assert s.paper.average_gain >= g0 * (1 - 1e-12)
        assert 1 <= s.paper.iterations <= sc.planner.max_iterations


def test_optimize_cycle_dispatches_and_reports_infeasible(paper: Scenario) -> None:
    x0 = np.asarray(paper.uav.start_m, dtype=float)
    short = paper.with_overrides({"timing.horizon_slots": 200})
    assert cy.optimize_cycle(short, 0, x0, 0, 0.0, method="paper") is None
    assert cy.optimize_cycle(short, 0, x0, 0, 0.0, method="brute-force") is None
    assert cy.optimize_cycle(short, 0, x0, 0, 0.0, method="threshold") is None
    with pytest.raises(ArgumentError, match=r"^cycle_method = 'simplex': unknown cycle method"):
        cy.optimize_cycle(paper, 0, x0, 0, 0.0, method="simplex")
    # The scenario file accepts exactly the optimizers there are.
    assert tuple(cy.OPTIMIZERS) == CYCLE_METHODS
    # Starting after the horizon: nothing fits.
    assert cy.optimize_cycle(paper, 0, x0, paper.horizon_slots, 0.0) is None


# --------------------------------------------------------------------------- #
# Exact timeline and transmission phase
# --------------------------------------------------------------------------- #
def check_cycle_timeline(sc: Scenario, c: Cycle, start_m: np.ndarray) -> None:
    """Every slot of a materialized cycle against the plan's time convention."""
    t0, F, S, g, d = (sc.sensing.attempt_slots, c.start_slot, c.sensing_start_slot,
                      c.generation_slot, c.delivery_slot)
    w = c.attempts
    target = sc.task_positions_m[c.task]
    assert F <= S <= g <= c.transmission_start_slot < d
    assert g == S + w * t0
    assert c.positions_m.shape == (d - F + 1, 3)
    # Flight: the clipped straight flight of geometry.sensing_flight.
    flight = geo.sensing_flight(start_m, target, S - F, sc.step_m, sc.uav.min_height_m,
                                sc.uav.max_height_m)
    np.testing.assert_allclose(c.positions_m[: S - F + 1], flight, rtol=0, atol=1e-9)
    # Attempts: hovering at the sensing point.
    np.testing.assert_array_equal(c.positions_m[S - F: g - F + 1],
                                  np.repeat(c.positions_m[S - F][None, :], w * t0 + 1, axis=0))
    dist = float(geo.distance_m(c.sensing_position_m, target))
    assert c.sensing_distance_m == pytest.approx(dist, rel=1e-12)
    p = math.exp(-sc.sensing.xi_per_m * dist)
    assert c.attempt_probability == pytest.approx(p, rel=1e-12)
    assert c.success_probability == pytest.approx(1 - (1 - p) ** w, rel=1e-12)
    assert c.success_probability >= sc.sensing.p_th
    # Transmission: slot j (start instant j) carries the rate at positions[j - F]
    # when its SNR reaches gamma_th; the delivery is the end of the slot in
    # which the bits reach omega x the data per attempt.
    thr = sc.radio.snr_threshold_db
    slots = np.arange(g, d)
    snr_all = snr_db_at(sc, c.positions_m[slots - F])
    carried = snr_all >= thr
    np.testing.assert_array_equal(c.tx_slots, slots[carried])
    assert c.transmission_start_slot == c.tx_slots[0]
    assert c.tx_slots[-1] == d - 1
    assert np.all(c.tx_snr_db >= thr)
    np.testing.assert_allclose(c.tx_snr_db, snr_all[carried], rtol=0, atol=1e-9)
    bits = sc.radio.bandwidth_hz * sc.timing.slot_s * np.log2(1 + 10 ** (snr_all / 10))
    np.testing.assert_allclose(c.tx_bits, bits[carried], rtol=1e-9)
    assert c.bits_required == w * sc.sensing.data_per_attempt_bits
    assert c.bits_sent == pytest.approx(float(np.sum(c.tx_bits)), rel=1e-12)
    assert c.bits_sent >= c.bits_required * (1 - 1e-12)
    assert c.bits_sent - c.tx_bits[-1] < c.bits_required  # delivered as soon as complete
    # Kinematics over the whole cycle; separation over the transmission.
    pos = c.positions_m
    assert np.all(geo.in_envelope(pos, sc.uav.min_height_m, sc.uav.max_height_m, tol_m=1e-9))
    assert np.all(np.linalg.norm(np.diff(pos, axis=0), axis=1) <= sc.step_m * (1 + 1e-9))
    tx = pos[g - F:]
    assert np.all(np.linalg.norm(tx - sc.bs_position_m, axis=1)
                  >= sc.bs.min_separation_m - 1e-6)


@pytest.mark.parametrize("name", ids)
def test_transmission_phase_of_small_instances(solved: dict[str, Solved], name: str) -> None:
    s = solved[name]
    for c in (s.paper_cycle, s.brute_cycle, s.threshold_cycle):
        check_cycle_timeline(s.sc, c, s.x0)


def test_paper_scenario_first_cycles_exact_timeline(paper: Scenario) -> None:
    x0 = np.asarray(paper.uav.start_m, dtype=float)
    for n in range(paper.n_tasks):
        c = cy.optimize_cycle(paper, n, x0, 0, 0.0)
        assert c is not None
        check_cycle_timeline(paper, c, x0)
    # Task A: the flight to the point above the target takes 953 slots (see
    # tests/model/test_geometry.py) and 4 attempts reach p_th = 0.99 at 25 m.
    c = cy.optimize_cycle(paper, 0, x0, 0, 0.0)
    assert (c.flight_slots, c.attempts, c.generation_slot) == (953, 4, 961)
    assert c.sensing_distance_m == pytest.approx(25.0, abs=1e-9)


def test_transmission_with_a_high_threshold_waits_for_the_snr(make_scenario) -> None:
    # With gamma_th = 40 dB the first slots of the upload from above a far
    # target carry nothing: the UAV flies toward the BS until the SNR reaches
    # the threshold, so the transmission starts after the generation.
    sc = make_scenario([(300.0, 0.0)], timing__horizon_slots=20000,
                       radio__snr_threshold_db=40.0)
    x0 = np.asarray(sc.uav.start_m, dtype=float)
    c = cy.optimize_cycle(sc, 0, x0, 0, 0.0)
    assert c is not None
    assert c.transmission_start_slot > c.generation_slot
    check_cycle_timeline(sc, c, x0)


def test_scalar_and_vectorised_transmission_profiles_agree(paper: Scenario) -> None:
    # The paper method uses the scalar twin, the brute force the vectorised
    # one: the same flight to rounding.
    starts = np.array([[150.0, 80.0, 25.0], [-90.0, -260.0, 25.0], [30.0, 5.0, 60.0],
                       [0.0, 0.0, 100.0]])
    need = 80e6
    vec = tr.transmission_profile(paper, starts, need, max_slots=3000)
    for j, x in enumerate(starts):
        sca = tr.transmission_profile_scalar(paper, x, need, 3000)
        L = sca.bits.shape[0]
        np.testing.assert_allclose(sca.s[:, 0], vec.s[: L + 1, j], rtol=0, atol=1e-6)
        np.testing.assert_allclose(sca.z[:, 0], vec.z[: L + 1, j], rtol=0, atol=1e-6)
        np.testing.assert_allclose(sca.bits[:, 0], vec.bits[:L, j], rtol=1e-9)
        assert sca.delivery_offset(np.array([need]), path=0)[0] == \
            vec.delivery_offset(np.array([need]), path=j)[0]


# --------------------------------------------------------------------------- #
# The flight-time equation (eq. "final Ts")
# --------------------------------------------------------------------------- #
def F_eq(x, Ts, d, xi, v):  # type: ignore[no-untyped-def]
    """F(x) of the module docstring, written here from the paper's equation."""
    m = 1.0 - np.exp(-xi * (d - v * x))
    with np.errstate(divide="ignore", invalid="ignore"):
        mlm = np.where(m > 0, m * np.log(m), 0.0)
    return mlm - (1 - m) * np.log(1 - m) - (1 - m) * (d * xi - Ts * xi * v)


def phi(x, Ts, d, xi, v):  # type: ignore[no-untyped-def]
    """(T_s - x) ln m: ln(1 - P) t0 under the linear-distance model (smaller is better)."""
    m = -np.expm1(-xi * (d - v * x))
    with np.errstate(divide="ignore"):
        return (Ts - x) * np.log(m)


flight_cases = st.tuples(
    st.floats(30.0, 500.0),  # d [m]
    st.floats(0.2, 8.0),  # xi d: p from 3e-4 to 0.8 (P not within rounding of 0 or 1)
    st.floats(0.05, 1.0),  # v [m/slot]
    st.floats(0.01, 0.99),  # T_s as a fraction of d / v (below: T_s >= d / v)
)


@settings(max_examples=150, deadline=None)
@given(flight_cases)
def test_flight_time_solves_the_equation_at_interior_roots(case) -> None:
    d, xid, v, frac = case
    xi = xid / d
    Ts = frac * d / v
    x = float(cy.optimal_flight_time(np.array([Ts]), d, xi, v)[0])
    hi = min(Ts, d / v)
    assert 0.0 <= x <= hi
    f = float(F_eq(x, Ts, d, xi, v))
    if 0 < x < hi * (1 - 1e-9):
        # Terms of F are O(1) (|m ln m| <= 1/e, xi d <= 8): the bracketing
        # solver leaves a residual of a few ulp times |F'| x.
        assert abs(f) <= 1e-10
        # A maximum of P: F changes sign from + to - at the root.
        h = 1e-6 * max(1.0, x)
        assert F_eq(max(x - h, 0.0), Ts, d, xi, v) > -1e-12
        assert F_eq(min(x + h, hi), Ts, d, xi, v) < 1e-12
    elif x == 0.0:
        assert float(F_eq(0.0, Ts, d, xi, v)) <= 0  # flying does not help
    # At x = T_s no attempt fits: F = m ln m < 0 there.
    assert F_eq(Ts * (1 - 1e-12), Ts, d, xi, v) < 0 or Ts >= d / v


@settings(max_examples=80, deadline=None)
@given(flight_cases)
def test_flight_time_is_the_maximizer_of_p_against_a_dense_grid(case) -> None:
    # Fixed T_s <= d / v under the linear-distance model; grid of 20001
    # points on [0, T_s]. Tolerance: phi(x) vs min phi on the grid, relative
    # 1e-9 (the root is located to machine precision; phi's minimum is flat).
    d, xid, v, frac = case
    xi = xid / d
    Ts = frac * d / v
    x = float(cy.optimal_flight_time(np.array([Ts]), d, xi, v)[0])
    grid = np.linspace(0.0, Ts, 20001)
    best = float(np.min(phi(grid, Ts, d, xi, v)))
    got = float(phi(x, Ts, d, xi, v))
    assert got <= best + 1e-9 * abs(best)
    assert abs(x - grid[np.argmin(phi(grid, Ts, d, xi, v))]) <= max(
        2 * Ts / 20000, 1e-3 * Ts) or got <= best  # unique maximizer, up to the grid step


def test_flight_time_beyond_d_over_v_flies_to_the_target() -> None:
    # T_s well above d / v: the linear model reaches distance 0, P = 1.
    d, xi, v = 200.0, 0.01, 0.2
    Ts = np.array([2000.0, 5000.0])
    x = cy.optimal_flight_time(Ts, d, xi, v)
    np.testing.assert_allclose(x, d / v, rtol=1e-9)
    P = -np.expm1((Ts - x) / 2 * np.log(-np.expm1(-xi * (d - v * x))))
    np.testing.assert_allclose(P, 1.0, rtol=0, atol=1e-12)


def test_flight_time_degenerate_inputs() -> None:
    Ts = np.array([10.0, 100.0])
    np.testing.assert_array_equal(cy.optimal_flight_time(Ts, 100.0, 0.0, 0.2), [0.0, 0.0])
    np.testing.assert_array_equal(cy.optimal_flight_time(Ts, 0.0, 0.01, 0.2), [0.0, 0.0])
    # A very short sensing time: no time to fly (x <= T_s).
    assert cy.optimal_flight_time(np.array([1e-3]), 100.0, 0.01, 0.2)[0] <= 1e-3


def test_flight_time_just_above_d_over_v_is_still_a_maximizer() -> None:
    d, xi, v, t0 = 265.5730841633753, 0.01, 0.2, 2
    Ts = 1328.0
    x = float(cy.optimal_flight_time(np.array([Ts]), d, xi, v)[0])
    grid = np.linspace(0.0, d / v * (1 - 1e-9), 200001)
    P_grid = -np.expm1((Ts - grid) / t0 * np.log(-np.expm1(-xi * (d - v * grid))))
    P_x = float(-np.expm1((Ts - x) / t0 * np.log(-np.expm1(-xi * (d - v * x)))))
    assert P_x >= float(np.max(P_grid)) - 1e-9


# --------------------------------------------------------------------------- #
# Remark 1: G_avg(T_s) first increases, then decreases
# --------------------------------------------------------------------------- #
def expanded_objective(Ts, d, xi, v, t0, A, Tt, T, t, age="paper"):  # type: ignore[no-untyped-def]
    """The paper's eq. "expanded average AoI gain" with T_s^f = f(T_s) from the equation.

    ``age="paper"``: the age factor ``A + T_s + T_t`` as printed; ``"drop"``:
    ``A + T_s``, the age drop of the definition of G (the convention of
    aoi_des.planning.cycle). The exponent ``(T_s - f)/t0`` is continuous, as in the
    paper. Where ``T_s >= d / v`` the linear model reaches the target and
    ``P = 1`` (see the test above for the solver right at that bound).
    """
    f = cy.optimal_flight_time(Ts, d, xi, v)
    m = -np.expm1(-xi * (d - v * f))
    with np.errstate(divide="ignore"):
        P = -np.expm1((Ts - f) / t0 * np.log(m))
    P = np.where(Ts >= d / v, 1.0, P)
    factor = (A + Ts + Tt) if age == "paper" else (A + Ts)
    return P * factor * (T - t - Ts - Tt) / (Ts + Tt)


def _sign_changes(G: np.ndarray) -> np.ndarray:
    s = np.sign(np.diff(G))
    s = s[s != 0]
    return s


PAPER_TASK_DISTANCES = [math.dist((0.0, 0.0, 100.0), (x, y, 0.0)) for x, y in
                        ((150, 80), (-220, 140), (-90, -260), (310, -170), (40, 420))]


@pytest.mark.parametrize("age", ["paper", "drop"])
@pytest.mark.parametrize("d", PAPER_TASK_DISTANCES, ids=list("ABCDE"))
def test_remark_1_unimodal_on_the_paper_scenario(d: float, age: str) -> None:
    # Table I (xi = 0.01, t0 = 2, 0.2 m/slot, T = 30000), the distance from
    # the start (0, 0, 100) to each task; a grid of start slots t, ages A
    # and transmission times T_t. Strictly: signs of the differences are
    # + ... + - ... - (one change).
    for t in (0, 15000):
        for A in (0.0, 3000.0):
            for Tt in (300.0, 1200.0):
                Ts = np.arange(2, 30000 - t - Tt, dtype=float)
                G = expanded_objective(Ts, d, 0.01, 0.2, 2, A, Tt, 30000, t, age)
                s = _sign_changes(G)
                changes = np.flatnonzero(s[1:] != s[:-1])
                assert len(changes) == 1 and s[0] > 0 and s[-1] < 0, (t, A, Tt)


@settings(max_examples=40, deadline=None)
@given(
    st.floats(30.0, 500.0),  # d
    st.floats(0.002, 0.03),  # xi
    st.integers(1, 4),  # t0
    st.integers(3000, 30000),  # T
    st.floats(0.0, 0.5),  # t / T
    st.floats(0.0, 5000.0),  # A_n(t)
    st.floats(50.0, 1500.0),  # T_t
    st.sampled_from(["paper", "drop"]),
)
def test_remark_1_at_most_two_maxima_split_by_the_onset_of_flight(
    d, xi, t0, T, tf, A, Tt, age
) -> None:
    # Over a wide domain Remark 1 holds only in a weaker form (see the
    # counterexample below): G_avg(T_s) has one local maximum, or two, the
    # first where flying does not pay yet (f(T_s) = 0) and the second where
    # it does (f(T_s) > 0). Neither maximum need be the global one.
    v = 0.2  # Table I: 20 m/s x 10 ms
    t = int(tf * T)
    Ts = np.arange(t0, T - t - Tt, dtype=float)
    if len(Ts) < 3:
        return
    G = expanded_objective(Ts, d, xi, v, t0, A, Tt, T, t, age)
    Gp = np.concatenate([[-np.inf], G, [-np.inf]])
    peaks = np.flatnonzero((Gp[1:-1] > Gp[:-2]) & (Gp[1:-1] >= Gp[2:]))
    assert 1 <= len(peaks) <= 2
    if len(peaks) == 2:
        f = cy.optimal_flight_time(Ts[peaks], d, xi, v)
        assert f[0] == 0.0 and f[1] > 0.0


def test_remark_1_counterexample_two_local_maxima() -> None:
    """A finding about the paper, not a bug of the package.

    Found by hypothesis: d = 216 m, xi = 0.01953125, t0 = 3, T = 3000, t = 0,
    A = 288, T_t = 50, the paper's age factor. With the optimal flight time
    of the paper's own equation, G_avg(T_s) has a local maximum at T_s = 254
    (the last T_s where flying does not pay) and its global maximum at
    T_s = 324: Remark 1's "first increases, then decreases" fails, by a dip
    of about 1e-6 of G (far above rounding, 1e-16). Random samples over the
    domain of the property test above find two maxima in ~1 % of the cases,
    with dips up to ~0.3 % of G; sometimes the first maximum is the global
    one (d = 376, xi = 0.01529, t0 = 1, T = 3000, A = 423, T_t = 50), so not
    even "decreasing after the maximum" holds. aoi-des enumerates every T_s,
    so its optimizer is not misled by the second maximum.
    """
    d, xi, t0, T, A, Tt = 216.0, 0.01953125, 3, 3000, 288.0, 50.0
    Ts = np.arange(t0, T - Tt, dtype=float)
    G = expanded_objective(Ts, d, xi, 0.2, t0, A, Tt, T, 0, "paper")
    interior = np.flatnonzero((G[1:-1] > G[:-2]) & (G[1:-1] >= G[2:])) + 1
    np.testing.assert_array_equal(Ts[interior], [254.0, 324.0])
    assert int(np.argmax(G)) == interior[1]
    dip = (G[interior[0]] - G[interior[0] + 1]) / G[interior[0]]
    assert 1e-7 < dip < 1e-5
    f = cy.optimal_flight_time(Ts[interior[0]: interior[0] + 2], d, xi, 0.2)
    assert f[0] == 0.0 and f[1] > 0.0  # the dip is where flying starts to pay


# --------------------------------------------------------------------------- #
# Proposition 2: T_s = T_s^f + omega t0 grows linearly in -ln(1 - p_th)
# --------------------------------------------------------------------------- #
P_TH = 1.0 - np.logspace(-1.0, -4.0, 40)  # 0.9 .. 0.9999


def _slope_error_bound(L: np.ndarray, t0: float) -> float:
    # Residuals of the ceiling lie in [0, t0); centring them (t0/2) does not
    # change the OLS slope, so |slope error| <= (t0/2) sum|L - mean| / sum (L - mean)^2.
    c = L - L.mean()
    return float(t0 / 2 * np.sum(np.abs(c)) / np.sum(c * c))


@pytest.mark.parametrize("d", [25.0, 60.0, 120.0, 200.0])
def test_proposition_2_sensing_time_linear_in_log_of_p_th(d: float) -> None:
    xi, t0, k = 0.01, 2, 953  # fixed geometry: the flight does not depend on p_th
    L = -np.log1p(-P_TH)
    Ts = np.array([k + t0 * int(attempts_needed(d, xi, p)) for p in P_TH], dtype=float)
    p = math.exp(-xi * d)
    slope_theory = t0 / -math.log1p(-p)  # slots per unit of -ln(1 - p_th)
    resid = Ts - (k + slope_theory * L)
    # omega = ceil(L / -ln(1 - p)): the residual is the rounding up, in [0, t0).
    assert np.all(resid >= -1e-9) and np.all(resid < t0 + 1e-9)
    slope, _ = np.polyfit(L, Ts, 1)
    bound = _slope_error_bound(L, t0)
    print(f"\n[d={d}] slope fit {slope:.4f} vs theory t0/-ln(1-p) = {slope_theory:.4f} "
          f"slots per unit -ln(1-p_th) (bound {bound:.4f}); residuals in "
          f"[{resid.min():.3f}, {resid.max():.3f}]")
    assert abs(slope - slope_theory) <= bound


def test_proposition_2_with_the_optimizer_on_the_paper_scenario(paper: Scenario) -> None:
    x0 = np.asarray(paper.uav.start_m, dtype=float)
    p_th = 1.0 - np.logspace(-1.0, -4.0, 13)
    cycles = [cy.optimize_cycle(paper.with_overrides({"sensing.p_th": float(q)}), 0, x0, 0, 0.0)
              for q in p_th]
    assert all(c is not None for c in cycles)
    flights = {c.flight_slots for c in cycles}
    # "T_s^f is not affected by the value of p_th": one flight time for all.
    assert len(flights) == 1
    t0 = paper.sensing.attempt_slots
    L = -np.log1p(-p_th)
    Ts = np.array([c.sensing_slots for c in cycles], dtype=float)
    d_s = cycles[0].sensing_distance_m
    np.testing.assert_array_equal(
        Ts - flights.pop(), [t0 * int(attempts_needed(d_s, paper.sensing.xi_per_m, q))
                             for q in p_th])
    slope, _ = np.polyfit(L, Ts, 1)
    theory = t0 / -math.log1p(-math.exp(-paper.sensing.xi_per_m * d_s))
    print(f"\n[paper, task A] T_s slope {slope:.4f} vs {theory:.4f} slots per unit "
          f"-ln(1-p_th); T_t by omega: "
          f"{sorted({(c.attempts, c.transmission_slots) for c in cycles})}")
    assert abs(slope - theory) <= _slope_error_bound(L, t0)
    # Second half of Proposition 2: T_t grows with omega, by ever smaller steps
    # (the rate rises along the transmission flight), up to one slot of rounding.
    by_w = dict(sorted({(c.attempts, c.transmission_slots) for c in cycles}))
    tt = np.array(list(by_w.values()), dtype=float)
    steps = np.diff(tt)
    assert np.all(steps > 0)
    assert np.all(np.diff(steps) <= 1.0)


def test_the_cycle_arrays_sum_the_bits_as_numpy_does() -> None:
    # bits_sent is numpy's pairwise sum of the upload's slots, to the last bit:
    # the compiled sum replicates it for every length (the blocks of 8 and
    # 128 elements and their halving).
    rng = np.random.default_rng(23)
    for n in [*range(0, 300), 1000, 1023, 4097, 20011, 70000]:
        bits = rng.uniform(0.0, 2e5, n + 3) * (rng.random(n + 3) > 0.2)
        sent = cy._cycle_arrays(np.zeros((1, 3)), 0, np.zeros((n + 1, 3)), bits, bits, n, 0)[4]
        assert sent == float(bits[:n].sum()), n
