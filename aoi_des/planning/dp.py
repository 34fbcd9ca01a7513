"""The dynamic program of Section V: the order of the update cycles.

The paper converts the scheduling of the update cycles (Subproblem 2, eq.
(14)) into a knapsack-like problem over start slots and solves it with the
recursion (18) over the preamble set ``P_i(t)`` and the contradictory
actions ``C_i(t)`` (Definition 1). Its model keeps the paper's independence
assumption: every cycle of task n lasts ``tau_n`` slots, computed once from
a reference start position.

aoi-des's DP has cells (instant ``t = 0..T``, class ``m``): the UAV is free
at ``t`` and its last cycle left it in class ``m``. Cell ``(t, m)`` holds the
best total reward of a schedule whose last cycle ends at ``t``, reached either
by leaving the UAV idle one slot (the recursion's first branch) or by a
cycle of some task n started at ``t - tau[m', n]`` (second branch: the
contradictory actions are exactly those overlapping that cycle).

* ``kind="reference"`` (the paper's model): one class; every cycle starts
  from one reference position, except the first cycle, computed from the
  UAV's real start. O(N T).
* ``kind="pairwise"``: class m is "the previous cycle was of task m" and a
  cycle starts where a cycle of m ends. O(N^2 T).

*Interpretation.* A cycle's reward depends on the task's previous update,
hence on earlier choices, which a DP over start slots does not see. aoi-des
carries along each cell's best path the per-task state (the expected
generation instant ``E[G_n]``, or the last generation instant for the
paper's reward) and evaluates the reward with the state of the predecessor
cell -- the usual "best path state" approximation; the DP is then exact for
its model only when the rewards do not depend on the state. The reward is
``P (g - E[G_n]) (T - d + 1)`` [slots^2] (the exact reduction of the
expected total AoI) or, with ``reward="approx"``, the paper's AoI gain
``P (g - g_prev) (T - d + 1)`` (Section III).

*Filling the cells.* :class:`DpTables` holds the DP's model in slots and
the cells being filled; :func:`fill_slotwise` is the recursion (18) one
instant at a time in numpy, over whole arrays of classes and tasks (the
reference), :func:`fill_compiled` the same recursion compiled, with the
same values and choices (what :func:`dp_schedule` runs). The compiled fill
keeps the cells' choices as runs of instants per class (:class:`DpRuns`:
a run of idle slots, or of cycles of one task from one class), which is
all a backtrack reads, and fills the tables only when asked: the planner
and the re-solves of the receding horizon write no table of ``T x N``
cells. A test checks that the two fills agree on every cell and that the
runs lead back to the tables' schedule.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", Section V: eq. (18), Definition 1, Proposition 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from aoi_des.config.scenario import Scenario
from aoi_des.config.sections import DP_MODELS
from aoi_des.errors import ArgumentError, choice_error
from aoi_des.model.jit import kernel
from aoi_des.planning.cycle import optimize_cycle_figures
from aoi_des.planning.transmission_cache import TransmissionCache


@dataclass(frozen=True)
class DpModel:
    """The DP's cycle model (the paper's independence assumption, Section V).

    Cycles of task n started from class m last ``duration[m, n]`` slots,
    generate their update ``generation_offset[m, n]`` slots after their
    start and succeed with ``probability[m, n]``. With the paper's model
    (``kind="reference"``) there is one class: every cycle starts from the
    same reference position. With ``kind="pairwise"`` class m is "the
    previous cycle was of task m" and the cycle starts where a cycle of m
    ends.

    Attributes
    ----------
    kind : str
        ``"reference"`` or ``"pairwise"``.
    duration, generation_offset : ndarray, shape (M, N)
        ``tau`` and ``T_s`` [slots]; ``inf`` where the cycle cannot deliver.
    probability : ndarray, shape (M, N)
        ``P`` [-].
    first_duration, first_generation_offset, first_probability : ndarray, shape (N,)
        The same for the first cycle, from the UAV's start.
    reference_m : ndarray, shape (3,)
        The reference start position [m].
    """

    kind: str
    duration: np.ndarray
    generation_offset: np.ndarray
    probability: np.ndarray
    first_duration: np.ndarray
    first_generation_offset: np.ndarray
    first_probability: np.ndarray
    reference_m: np.ndarray

    @cached_property
    def in_slots(self) -> _ModelSlots:
        """The model as :class:`DpTables` reads it, but the horizon (computed once per model:
        rolling-dp fills from one model at every epoch)."""
        return _ModelSlots.of(self)


@dataclass(frozen=True)
class _ModelSlots:
    """A :class:`DpModel`'s arrays in the form :class:`DpTables` holds them.

    ``duration`` is ``tau`` where a cycle delivers and 0 elsewhere (a
    table puts ``T + 1`` there); ``tau_min`` and ``tau_max`` are over the
    cycles that deliver (``None`` without any). ``empty``: rows-free tables
    of the cells (shared: they have no element to write).
    """

    ok: np.ndarray
    duration: np.ndarray
    Ts: np.ndarray
    ftau: np.ndarray
    fTs: np.ndarray
    tau_min: int | None
    tau_max: int | None
    empty: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

    @classmethod
    def of(cls, model: DpModel) -> _ModelSlots:
        ok = np.isfinite(model.duration)
        f_ok = np.isfinite(model.first_duration)
        M = model.duration.shape[0]
        tau = np.where(ok, model.duration, 0.0).astype(np.int64)
        return cls(ok=ok, duration=tau, Ts=np.where(ok, model.generation_offset, 0.0),
                   ftau=np.where(f_ok, model.first_duration, -1).astype(np.int64),
                   fTs=np.where(f_ok, model.first_generation_offset, 0.0),
                   tau_min=int(tau[ok].min()) if ok.any() else None,
                   tau_max=int(tau[ok].max()) if ok.any() else None,
                   empty=(np.full((M, 0), -np.inf).T, np.full((M, 0), -2, dtype=np.int64).T,
                          np.zeros((M, 0), dtype=np.int64).T,
                          np.zeros((M, 0), dtype=np.int64).T))


def _cycle_figures(scenario: Scenario, n: int, pos: np.ndarray, cycle_method: str | None,
                   cache: TransmissionCache) -> tuple[float, float, float, np.ndarray | None]:
    """(duration, sensing slots, P, end position) of a cycle of task n from ``pos`` at t = 0."""
    g0 = -float(scenario.timing.initial_age_slots)
    c = optimize_cycle_figures(scenario, n, pos, 0, g0, method=cycle_method, cache=cache)
    if c is None:
        return np.inf, np.inf, 0.0, None
    return float(c.duration_slots), float(c.sensing_slots), c.success_probability, c.end_position_m


def check_dp_model(kind: str, field: str = "kind") -> None:
    """Raise :class:`~aoi_des.errors.ArgumentError` (``field``) for an unknown DP model."""
    if kind not in DP_MODELS:
        raise choice_error(ArgumentError, field, kind, DP_MODELS, "DP model")


def dp_model(scenario: Scenario, cycle_method: str | None = None, kind: str = "reference", *,
             cache: TransmissionCache | None = None) -> DpModel:
    """Build the DP's cycle model.

    The reference position of the paper's model is where transmissions end:
    the centroid of the end points of one cycle of each task started at the
    point of best SNR (the paper argues these end points are similar, which
    is what justifies the independence assumption).

    Parameters
    ----------
    scenario : Scenario
    cycle_method : str, optional
        One-cycle optimizer (default ``scenario.planner.cycle_method``).
    kind : {"reference", "pairwise"}
        The cycle model (see the module docstring).
    cache : TransmissionCache, optional
        Transmission flights shared by the model's cycles.

    Returns
    -------
    DpModel

    Raises
    ------
    ArgumentError
        Field ``kind`` for an unknown model.
    """
    check_dp_model(kind)
    cache = cache if cache is not None else TransmissionCache()
    N = scenario.n_tasks
    _, best = cache.best_snr(scenario)

    def figures(start: np.ndarray) -> list[tuple[float, float, float, Any]]:
        return [_cycle_figures(scenario, n, start, cycle_method, cache) for n in range(N)]

    ends = [f[3] for f in figures(best)]
    ends_ok = [e for e in ends if e is not None]
    ref = np.mean(ends_ok, axis=0) if ends_ok else np.asarray(best)
    first = figures(np.asarray(scenario.uav.start_m, dtype=float))
    starts = [ref] if kind == "reference" else [e if e is not None else ref for e in ends]
    figs = [figures(st) for st in starts]

    def arr(rows: list[list[tuple[float, float, float, Any]]], i: int) -> np.ndarray:
        return np.array([[r[i] for r in row] for row in rows], dtype=float)

    return DpModel(kind, arr(figs, 0), arr(figs, 1), arr(figs, 2),
                   arr([first], 0)[0], arr([first], 1)[0], arr([first], 2)[0], np.asarray(ref))


def dp_schedule_from(scenario: Scenario, model: DpModel, start_slot: int,
                     state: np.ndarray, reward: str = "exact") -> list[int]:
    """The DP of :func:`dp_schedule` from a realized state (the receding horizon).

    The remaining horizon ``start_slot..T`` on the shifted axis ``t' = t -
    start_slot``: the first cycle is the model's ``first_*`` (from where the
    UAV is), the per-task states start at ``state - start_slot`` (the
    generation instants, or their expectations, at ``start_slot``), and the
    rewards' weights ``T - t + 1`` are unchanged by the shift.

    Parameters
    ----------
    scenario : Scenario
    model : DpModel
        Its ``first_*`` arrays are the cycles from the UAV's current position.
    start_slot : int
        The decision instant [slot].
    state : ndarray, shape (N,)
        Per task the generation instant of its freshest update at the BS
        (or its expectation) [slot].
    reward : {"exact", "approx"}

    Returns
    -------
    list of int
        The task order of the best schedule from ``start_slot`` (empty when
        no cycle fits).
    """
    horizon = scenario.horizon_slots - int(start_slot)
    if horizon < 1:
        return []
    d = DpTables.of(scenario, model, reward, horizon,
                   np.asarray(state, dtype=float) - float(start_slot), tables=False)
    return _backtrack_runs(d, fill_compiled(d))[0]


# ---------------------------------------------------------------------------
# filling the cells: the recursion (18)
# ---------------------------------------------------------------------------
@dataclass
class DpTables:
    """The DP's arrays: the model in slots, and the cells being filled.

    ``V[t, m]`` best total reward [slots^2]; ``back_task`` the task of the
    cycle ending at the cell (-1 idle, -2 unreachable), ``back_t``,
    ``back_c`` the predecessor cell. Each is stored class by class
    (Fortran order: the instants of one class are contiguous, as the
    compiled fill writes them). Without ``tables`` they have no rows: the
    compiled fill keeps only its runs (:func:`fill_compiled`), all a
    backtrack needs. The task states along the best paths (``E[G_n]`` or
    the last ``g_n``) [slot] live in the fills. ``tau_min`` and
    ``tau_max``: the shortest and longest cycle that delivers (``T + 1``
    and 0 without any).
    """

    T: int
    N: int
    M: int
    pairwise: bool
    exact: bool
    g0: np.ndarray
    ok: np.ndarray
    tau: np.ndarray
    Ts: np.ndarray
    P: np.ndarray
    ftau: np.ndarray
    fTs: np.ndarray
    fP: np.ndarray
    V: np.ndarray
    back_task: np.ndarray
    back_t: np.ndarray
    back_c: np.ndarray
    tau_min: int
    tau_max: int

    @classmethod
    def of(cls, scenario: Scenario, model: DpModel, reward: str, horizon: int | None = None,
           initial_state: np.ndarray | None = None, tables: bool = True) -> DpTables:
        T = scenario.horizon_slots if horizon is None else int(horizon)
        N = scenario.n_tasks
        M = model.duration.shape[0]
        g0 = np.full(N, -float(scenario.timing.initial_age_slots)) if initial_state is None \
            else np.asarray(initial_state, dtype=float)
        m = model.in_slots
        if tables:
            V = np.full((M, T + 1), -np.inf).T
            back_task = np.full((M, T + 1), -2, dtype=np.int64).T
            back_t = np.zeros((M, T + 1), dtype=np.int64).T
            back_c = np.zeros((M, T + 1), dtype=np.int64).T
        else:
            V, back_task, back_t, back_c = m.empty
        return cls(
            T=T, N=N, M=M, pairwise=model.kind == "pairwise", exact=reward == "exact", g0=g0,
            ok=m.ok, tau=np.where(m.ok, m.duration, T + 1), Ts=m.Ts, P=model.probability,
            ftau=m.ftau, fTs=m.fTs, fP=model.first_probability,
            V=V, back_task=back_task, back_t=back_t, back_c=back_c,
            tau_min=m.tau_min if m.tau_min is not None else T + 1,
            tau_max=m.tau_max if m.tau_max is not None else 0,
        )

    def updated_state(self, g_prev: np.ndarray, p: np.ndarray, g: np.ndarray) -> np.ndarray:
        """A task's state after its update of probability ``p`` generated at ``g``."""
        return p * g + (1 - p) * g_prev if self.exact else g


def fill_slotwise(d: DpTables) -> None:
    """The DP recursion one instant at a time (reference for :func:`fill_compiled`).

    The body follows the recursion's branches in order (cycle candidates,
    the first cycle, the idle branch, the new cells' states) and is kept in
    one piece so that it reads as the recursion; it exists to check the
    blocked fill.
    """
    T, N, M = d.T, d.N, d.M
    state = np.full((T + 1, M, N), d.g0)  # the task states of every cell (t, m)
    mm, nn = np.meshgrid(np.arange(M), np.arange(N), indexing="ij")
    classes = np.arange(M)
    started = False
    for t in range(1, T + 1):
        first = d.ftau == t
        if not (started or first.any()):
            continue
        started = True
        # Candidates (m, n): a cycle of n started at u = t - tau[m, n] in class m.
        u = t - d.tau
        valid = d.ok & (u >= 1)
        uu = np.where(valid, u, 0)
        prev = state[uu, mm, nn]
        cand = np.where(valid, d.V[uu, mm] + d.P * (uu + d.Ts - prev) * (T - t + 1), -np.inf)
        if d.pairwise:
            # A cycle of task n always lands in class n: reduce over the origin m.
            from_c = np.argmax(cand, axis=0)  # (N,)
            val, task = cand[from_c, np.arange(N)], np.arange(N)
        else:
            # One class: reduce over every (m = 0, n).
            n_best = int(np.argmax(cand[0]))
            val, from_c, task = np.array([cand[0, n_best]]), np.array([0]), np.array([n_best])
        from_t = uu[from_c, task]
        # The first cycle, from the UAV's start (instant 0).
        fval = np.where(first, d.fP * (d.fTs - d.g0) * (T - t + 1), -np.inf)
        if d.pairwise:
            fv, ftask = fval, np.arange(N)
        else:
            k = int(np.argmax(fval))
            fv, ftask = fval[[k]], np.array([k])
        use_first = fv > val
        val = np.where(use_first, fv, val)
        task = np.where(use_first, ftask, task)
        from_t = np.where(use_first, 0, from_t)
        from_c = np.where(use_first, -1, from_c)
        # The idle branch: wait one slot in the same class.
        idle = (d.V[t - 1] > val) if t >= 2 else np.zeros(M, dtype=bool)
        val = np.where(idle, d.V[t - 1], val)
        task = np.where(idle, -1, task)
        from_t = np.where(idle, t - 1, from_t)
        from_c = np.where(idle, classes, from_c)
        reach = np.isfinite(val)
        if not reach.any():
            continue
        d.V[t] = val
        d.back_task[t] = np.where(reach, task, -2)
        d.back_t[t] = from_t
        d.back_c[t] = from_c
        src = np.maximum(from_c, 0)
        state[t] = np.where((from_c >= 0)[:, None], state[from_t, src], d.g0)
        moved = reach & (task >= 0)
        if moved.any():
            c_idx = np.flatnonzero(moved)
            n_idx = task[c_idx]
            fc = from_c[c_idx]
            is_first = fc < 0
            fc0 = np.maximum(fc, 0)
            p_n = np.where(is_first, d.fP[n_idx], d.P[fc0, n_idx])
            g = np.where(is_first, d.fTs[n_idx], from_t[c_idx] + d.Ts[fc0, n_idx])
            e = np.where(is_first, d.g0[n_idx], state[from_t[c_idx], fc0, n_idx])
            state[t, c_idx, n_idx] = d.updated_state(e, p_n, g)


def fill_compiled(d: DpTables) -> DpRuns:
    """The DP recursion of :func:`fill_slotwise`, compiled: the same cells, values and choices.

    A cycle lasts at least ``tau_min`` slots, so every cycle ending in a
    block of ``tau_min`` instants starts before the block: the cells of a
    block are computed from final cells of earlier blocks (the cycles) and
    from the previous instant of their own class (the idle branch), so a
    block is finished class by class. Each cell's task states and value are
    kept in a ring of the last ``tau_max + tau_min + 1`` instants (no cycle
    reaches further back). :func:`_fill` is the loop.

    Returns
    -------
    DpRuns
        The cells' choices as runs of instants per class, and the best
        cell: what :func:`_backtrack_runs` reads (the tables, when ``d``
        has them, are filled too).
    """
    tau_min, tau_max, M = d.tau_min, d.tau_max, d.M
    # Run-major (run r of class c at [r, c]): a fill has some tens of runs per class,
    # and the rows they fill share a few pages. Class-major rows of T + 1 runs each
    # would start a page of their own per class and array, every one a page fault
    # of some microseconds on first touch (most of the solves of rolling-dp).
    # Room for RUNS_KEPT runs per class first (a fill has tens to hundreds), all T + 1
    # when a class needs more (the fill stops and starts again). See RUNS_KEPT.
    rows = min(d.T + 1, RUNS_KEPT)
    while True:
        start = np.empty((rows, M), dtype=np.int64)
        kind = np.empty((rows, M), dtype=np.int64)
        task = np.empty((rows, M), dtype=np.int64)
        count = np.zeros(M, dtype=np.int64)
        t, c, top, finite = _fill(d.T, d.pairwise, d.exact, d.g0, d.ok, d.tau, d.Ts, d.P,
                                  d.ftau, d.fTs, d.fP, d.V, d.back_task, d.back_t, d.back_c,
                                  max(1, min(tau_min, d.T)), tau_max, start, kind, task, count)
        if t >= 0:
            return DpRuns(start, kind, task, count, int(t), int(c), float(top), bool(finite))
        rows = d.T + 1  # a class had more runs than rows: never more than its instants


@dataclass(frozen=True)
class DpRuns:
    """The compiled fill's choices, as runs of instants per class, and its best cell.

    Run ``r`` of class ``c`` covers the instants ``start[r, c]`` up to the
    next run's start (or ``T``); ``kind[r, c]`` is ``-3`` (idle: each cell
    from the previous instant), ``-2`` (unreachable), ``-1`` (the first
    cycle, of task ``task[r, c]``) or the origin class ``m >= 0`` of cycles
    of task ``task[r, c]`` (each from instant ``t - tau[m, task]``).
    ``count[c]`` runs per class (rows beyond are unset). The best cell is ``np.argmax(V)``'s
    (the first largest in ``(t, c)`` order, the first nan if any), of value
    ``top``; ``finite``: whether any cell is finite.
    """

    start: np.ndarray
    kind: np.ndarray
    task: np.ndarray
    count: np.ndarray
    t: int
    c: int
    top: float
    finite: bool


#: Runs per class the compiled fill has room for at first (:func:`fill_compiled`). The
#: paper scenario's fills have up to about a hundred (dp at T = 30000) and rolling-dp's
#: some tens, N = 20 at T = 10^5 some hundreds; a fill with more starts again with room
#: for every instant. The runs are stored run-major, so that the rows a fill writes
#: share a few pages (a page touched for the first time costs some microseconds).
RUNS_KEPT = 1024

#: The kinds of a cell's task states in :func:`_fill`'s runs (an origin class is >= 0).
_IDLE, _NONE, _FIRST = -3, -2, -1


@kernel
def _fill(T: int, pairwise: bool, exact: bool, g0: np.ndarray, ok: np.ndarray, tau: np.ndarray,
          Ts: np.ndarray, P: np.ndarray, ftau: np.ndarray, fTs: np.ndarray, fP: np.ndarray,
          V: np.ndarray, back_task: np.ndarray, back_t: np.ndarray, back_c: np.ndarray,
          block: int, tau_max: int, run_start: np.ndarray, run_kind: np.ndarray,
          run_task: np.ndarray, runs_of: np.ndarray) -> tuple[int, int, float, bool]:
    """:func:`fill_slotwise`'s recursion on the arrays of :class:`DpTables` (filled in place).

    The runs of every class go to ``run_start``, ``run_kind``,
    ``run_task`` and ``runs_of`` (:class:`DpRuns`); the tables are filled
    when they have rows. Returns the best cell ``(t, c)``, its value and
    whether any cell is finite (:class:`DpRuns`); ``t = -1`` when a class
    has more runs than ``run_start`` has rows (the fill stops there).

    ``S[c, n, t % ring]`` holds the task-``n`` state of cell ``(t, c)`` and
    ``VT[c, t % ring]`` its value. Per block and class, three passes:

    1. the best cycle ending at each instant (the first origin class or
       task of equals): the candidates of one pair (class, task) read the
       pair's values and states at consecutive instants, one contiguous
       stretch of ``VT`` and of ``S`` per turn of the ring, computed
       element by element with the recursion's arithmetic (``float(u)``
       and the weights ``T - t + 1`` read from tables) and kept when
       strictly better, branch-free between two buffers so that the
       compiler vectorizes it; a pair whose candidates are all below the
       class's value before the block is skipped (*never better than
       waiting*, below);
    2. per instant, in order, the recursion's branches: that cycle, the
       first cycle if strictly better, the idle branch if strictly better;
       the cell's value and choice, and its task states' source as runs of
       instants (idle, unreachable, the first cycle, cycles from one
       origin class of one task). The instants after a step that take its
       branch again, up to the next instant where a first cycle ends, are
       crossed in a loop of one comparison each: waiting while the value
       kept is strictly larger than the best cycle, the same best cycle
       while it is finite and not below the instant before, unreachable
       while no value is finite;
    3. the task states, run by run and task by task: a constant over an
       idle run (the state before it), ``g0`` where unreachable, the
       source cells' states over a run of cycles (contiguous in the ring,
       their sources too), the cycle's task updated.

    An unreachable cell's states are never read into a reachable cell
    (its value is ``-inf``: no cycle from it and no idle slot after it is
    ever strictly better), so they are ``g0``.

    Never better than waiting: a cell's value is at least the previous
    instant's of its class (the idle branch is taken when strictly better;
    no value is ever ``nan``: a ``nan`` candidate is never kept), so every
    instant of a block after the first one waits for at least ``L =
    V[b0 - 1, c]``. A pair's candidates in the block are at most ``U =
    V[u_hi, m] + P ((u_hi + Ts) - floor_n) W[t_lo]`` -- its latest source
    instant ``u_hi`` (values grow with the instant), its earliest instant
    ``t_lo`` (the weights fall), ``floor_n`` below every state of task ``n``
    -- and rounding keeps that order (a rounded sum or product of
    non-negative operands grows with each of them; a negative age makes
    the product at most 0). With ``U < L`` none is ever kept: where the
    idle branch wins the cell waits whatever the best cycle was (and a
    first cycle that beats a lower best cycle is beaten by the idle one
    too); elsewhere the best cycle is at least ``L`` and the pair's
    candidates, below it, were never the first largest. A task's state is
    a convex combination of ``g0[n]`` and generation instants (``u + Ts
    >= 1 + Ts``, ``fTs``) up to rounding, a few ulps per update, so
    ``floor_n`` is their minimum less one slot and a bound on the rounding
    of ``T + 1`` updates.
    """
    M, N = tau.shape
    ring = tau_max + block + 1
    # Every slot is written before it is read (a cycle reads instants >= 1 of earlier
    # blocks, the idle branch the previous instant from t = 2 on): no initial fill.
    S = np.empty((M, N, ring))
    VT = np.empty((M, ring))
    W = np.empty(T + 1)  # the weights T - t + 1 [slots], and the instants as floats
    UF = np.empty(T + 1)
    for t in range(T + 1):
        W[t] = float(T - t + 1)
        UF[t] = float(t)
    K = M if pairwise else N  # candidates of a class: one per origin class, or per task
    floor = np.empty(N)  # below every state of each task (docstring: never better than waiting)
    for n in range(N):
        x = min(g0[n], fTs[n])
        for m in range(M):
            x = min(x, 1.0 + Ts[m, n])
        # Less one slot and the rounding of at most T + 1 updates (each a few ulps of
        # operands below |g0| + T + tau_max): far below a slot but for absurd ages.
        floor[n] = x - 1.0 - 1e-15 * (abs(g0[n]) + 2.0 * (T + tau_max)) * (T + 1)
    bv = np.empty((2, block))
    ba = np.empty((2, block), dtype=np.int64)
    run_j = np.empty(block + 1, dtype=np.int64)  # first instant (in the block) of each run
    run_k = np.empty(block, dtype=np.int64)  # _IDLE, _NONE, _FIRST, or the origin class
    run_n = np.empty(block, dtype=np.int64)
    keep = V.shape[0] > 0  # the tables are filled
    top, top_t, top_c = -math.inf, 0, 0  # cell (0, 0), -inf: every cell's value is -inf
    nan, nan_t, nan_c, finite = False, 0, 0, False
    run_val = np.empty(block)  # the value of an idle run, or of the first cycle
    for b0 in range(1, T + 1, block):
        nb = min(block, T + 1 - b0)
        h0 = b0 % ring
        for c in range(M):
            # 1. The best cycle ending at each instant of the block.
            bi = 0
            for j in range(nb):
                bv[0, j] = -math.inf
                ba[0, j] = 0
            # What the idle branch keeps at least over the block (none in the first).
            wait = VT[c, h0 - 1] if b0 > 1 else -math.inf
            for k in range(K):
                m, n = (k, c) if pairwise else (0, k)
                if not ok[m, n]:
                    continue
                tmn, p, ts = tau[m, n], P[m, n], Ts[m, n]
                # Instants with u = t - tau >= 1, in stretches that do not wrap the ring.
                j = min(max(0, 1 + tmn - b0), nb)
                if j == nb:
                    continue  # none in the block: the best so far stays
                u_hi = b0 + nb - 1 - tmn
                high = VT[m, u_hi % ring]  # the largest value of the pair's sources
                if high == -math.inf:
                    continue  # unreachable sources: every candidate is -inf, never kept
                if p >= 0.0 and high + p * ((UF[u_hi] + ts) - floor[n]) * W[b0 + j] < wait:
                    continue  # never better than waiting (docstring)
                ib, ia, ob, oa = bv[bi], ba[bi], bv[1 - bi], ba[1 - bi]
                for i in range(j):
                    ob[i] = ib[i]
                    oa[i] = ia[i]
                slot = (b0 + j - tmn) % ring
                while j < nb:
                    seg = min(nb - j, ring - slot)
                    u0 = b0 + j - tmn
                    vt, ss = VT[m, slot:slot + seg], S[m, n, slot:slot + seg]
                    uf, ww = UF[u0:u0 + seg], W[b0 + j:b0 + j + seg]
                    xb, xa, yb, ya = ib[j:j + seg], ia[j:j + seg], ob[j:j + seg], oa[j:j + seg]
                    for i in range(seg):
                        v = vt[i] + p * ((uf[i] + ts) - ss[i]) * ww[i]
                        x, a = xb[i], xa[i]
                        yb[i] = max(x, v)  # v if v > x else x
                        ya[i] = a + (k - a) * (v > x)
                    j += seg
                    slot = 0
                bi = 1 - bi
            best, arg = bv[bi], ba[bi]
            # 2. The cells' choices, instant by instant, as runs.
            lo, hi = (c, c + 1) if pairwise else (0, N)
            first = False
            for n in range(lo, hi):
                first = first or b0 <= ftau[n] < b0 + nb
            # The value of the instant before (-inf before t = 1: no idle slot at t = 1).
            prev = VT[c, h0 - 1] if b0 > 1 else -math.inf
            runs, kind_now, task_now = 0, _IDLE - 1, -1
            j = 0
            while j < nb:
                val = best[j]
                kind, task = (arg[j], c) if pairwise else (0, arg[j])
                if first:
                    # The first cycle, from the UAV's start (instant 0): class n of
                    # task n, or the best task in class 0.
                    t = b0 + j
                    fv, fn = -math.inf, 0
                    for n in range(lo, hi):
                        if ftau[n] == t:
                            x = fP[n] * (fTs[n] - g0[n]) * W[t]
                            if x > fv:
                                fv, fn = x, n
                    if fv > val:
                        val, kind, task = fv, _FIRST, fn
                # The idle branch: wait one slot in the same class.
                if prev > val:
                    val, kind, task = prev, _IDLE, -1
                elif not math.isfinite(val):
                    kind, task = _NONE, -1
                if kind != kind_now or task != task_now or kind == _FIRST:
                    run_j[runs], run_k[runs], run_n[runs] = j, kind, task
                    run_val[runs] = val
                    runs += 1
                    kind_now, task_now = kind, task
                prev = val
                j += 1
                # The instants after it that take its branch again, up to the next
                # instant where a first cycle ends: in one loop each, what the steps
                # above would do.
                end = nb
                if first:
                    for n in range(lo, hi):
                        if j <= ftau[n] - b0 < end:
                            end = ftau[n] - b0
                if kind == _IDLE:  # waiting while no cycle is better than the value kept
                    while j < end and prev > best[j]:
                        j += 1
                elif kind >= 0:  # the same best cycle, never below the instant before
                    a = arg[j - 1]
                    while j < end and arg[j] == a and not prev > best[j] \
                            and math.isfinite(best[j]):
                        prev = best[j]
                        j += 1
                elif kind == _NONE:  # unreachable (before the first cycles end)
                    while j < end and not prev > best[j] and not math.isfinite(best[j]):
                        prev = best[j]
                        j += 1
            run_j[runs] = nb
            r0 = runs_of[c]
            if r0 + runs > run_start.shape[0]:
                return -1, c, -math.inf, False  # no room for the runs: given more, again
            for r in range(runs):
                run_start[r0 + r, c] = b0 + run_j[r]
                run_kind[r0 + r, c] = run_k[r]
                run_task[r0 + r, c] = run_n[r]
            runs_of[c] = r0 + runs
            # 3. The cells' values, choices and task states, run by run.
            for r in range(runs):
                j0, j1, kind, task, val = run_j[r], run_j[r + 1], run_k[r], run_n[r], run_val[r]
                # np.argmax(V): the first largest cell in (t, c) order (the first nan, if any).
                if kind >= 0:  # finite values: the run's largest, at its first instant
                    # A run of cycles never falls (an instant below the one before
                    # waits), so its largest value is its last, first where the
                    # values equal to it start.
                    x = best[j1 - 1]
                    if x >= top:
                        j = j1 - 1
                        while j > j0 and best[j - 1] == x:
                            j -= 1
                        if x > top or b0 + j < top_t or (b0 + j == top_t and c < top_c):
                            top, top_t, top_c = x, b0 + j, c
                    finite = True
                elif kind == _NONE:  # -inf, which never wins (cell (0, 0) is first), inf, nan
                    for j in range(j0, j1):
                        t, x = b0 + j, best[j]
                        if x >= top:
                            if x > top or t < top_t or (t == top_t and c < top_c):
                                top, top_t, top_c = x, t, c
                        elif x != x and (not nan or t < nan_t or (t == nan_t and c < nan_c)):
                            nan, nan_t, nan_c = True, t, c
                else:  # one value over the run, first at its first instant
                    t = b0 + j0
                    if val >= top and (val > top or t < top_t or (t == top_t and c < top_c)):
                        top, top_t, top_c = val, t, c
                    elif val != val and (not nan or t < nan_t or (t == nan_t and c < nan_c)):
                        nan, nan_t, nan_c = True, t, c
                    finite = finite or math.isfinite(val)
                if not keep:
                    pass
                elif kind >= 0:
                    tk = tau[kind, task]
                    for j in range(j0, j1):
                        t = b0 + j
                        V[t, c] = best[j]
                        back_task[t, c] = task
                        back_t[t, c] = t - tk
                        back_c[t, c] = kind
                elif kind == _IDLE:
                    for j in range(j0, j1):
                        t = b0 + j
                        V[t, c] = val
                        back_task[t, c] = -1
                        back_t[t, c] = t - 1
                        back_c[t, c] = c
                elif kind == _FIRST:
                    t = b0 + j0
                    V[t, c] = val
                    back_task[t, c] = task
                    back_t[t, c] = 0
                    back_c[t, c] = -1
                else:
                    for j in range(j0, j1):
                        t = b0 + j
                        fc, n = (arg[j], c) if pairwise else (0, arg[j])
                        V[t, c] = best[j]
                        back_task[t, c] = -2
                        back_t[t, c] = t - tau[fc, n] if best[j] > -math.inf else 0
                        back_c[t, c] = fc
                j = j0
                h = (h0 + j) % ring
                while j < j1:
                    seg = min(j1 - j, ring - h)
                    out = VT[c, h:h + seg]
                    if kind >= 0 or kind == _NONE:
                        src = best[j:j + seg]
                        for i in range(seg):
                            out[i] = src[i]
                    else:
                        for i in range(seg):
                            out[i] = val
                    j += seg
                    h = 0
                if kind < 0:
                    for n in range(N):
                        if kind == _IDLE:
                            x = S[c, n, (h0 + j0 - 1) % ring]
                        else:
                            x = g0[n]
                            if kind == _FIRST and n == task:
                                p = fP[n]
                                x = p * fTs[n] + (1 - p) * x if exact else fTs[n]
                        j = j0
                        h = (h0 + j) % ring
                        while j < j1:
                            seg = min(j1 - j, ring - h)
                            out = S[c, n, h:h + seg]
                            for i in range(seg):
                                out[i] = x
                            j += seg
                            h = 0
                    continue
                # Cycles of `task` from class `kind`, started tau slots before.
                tk = tau[kind, task]
                p, ts = P[kind, task], Ts[kind, task]
                for n in range(N):
                    j = j0
                    h = (h0 + j) % ring
                    s = (b0 + j - tk) % ring
                    while j < j1:
                        seg = min(j1 - j, ring - h, ring - s)
                        out, src = S[c, n, h:h + seg], S[kind, n, s:s + seg]
                        if n != task:
                            for i in range(seg):
                                out[i] = src[i]
                        else:
                            uf = UF[b0 + j - tk:b0 + j - tk + seg]
                            if exact:
                                for i in range(seg):
                                    out[i] = p * (uf[i] + ts) + (1 - p) * src[i]
                            else:
                                for i in range(seg):
                                    out[i] = uf[i] + ts
                        j += seg
                        h = (h + seg) % ring
                        s = (s + seg) % ring
    if nan:
        return nan_t, nan_c, math.nan, finite
    return top_t, top_c, top, finite


def _backtrack(d: DpTables) -> tuple[list[int], list[int], float]:
    """The best cell's schedule: task order, delivery instants, value."""
    best = int(np.argmax(d.V))  # the first largest cell (the first nan, if any)
    top = float(d.V.flat[best])
    # A finite largest value: some cell is finite; -inf: every cell is (one pass
    # over the cells instead of two); otherwise the general test.
    if top == -math.inf or (not math.isfinite(top) and not np.isfinite(d.V).any()):
        return [], [], 0.0
    t_end, c_end = np.unravel_index(best, d.V.shape)
    seq: list[int] = []
    deliveries: list[int] = []
    t, c = int(t_end), int(c_end)
    while t > 0:
        bt = int(d.back_task[t, c])
        if bt >= 0:
            seq.append(bt)
            deliveries.append(t)
        t, c = int(d.back_t[t, c]), int(d.back_c[t, c])
        if c < 0:
            break
    return seq[::-1], deliveries[::-1], float(d.V[t_end, c_end])


def _backtrack_runs(d: DpTables, runs: DpRuns) -> tuple[list[int], list[int], float]:
    """:func:`_backtrack` on the compiled fill's runs (the same schedule and value)."""
    top = runs.top
    if top == -math.inf or (not math.isfinite(top) and not runs.finite):
        return [], [], 0.0
    seq, deliveries = _walk(runs.start, runs.kind, runs.task, runs.count, d.tau, runs.t, runs.c)
    return seq.tolist(), deliveries.tolist(), top


@kernel
def _walk(start: np.ndarray, kind: np.ndarray, task: np.ndarray, count: np.ndarray,
          tau: np.ndarray, t: int, c: int) -> tuple[np.ndarray, np.ndarray]:
    """The best path back from cell ``(t, c)`` through the runs (:class:`DpRuns`).

    Returns the tasks of its cycles and their delivery instants, in order.
    An idle run is crossed at once (its cells lead to the instant before
    it); an unreachable cell ends the walk (only the best cell of a
    ``nan`` value can be one).
    """
    # A cycle lasts at least min(tau) >= 1 slots: at most t // min(tau) + 1 of them.
    most = t // max(1, tau.min()) + 1
    seq = np.empty(most, dtype=np.int64)
    deliveries = np.empty(most, dtype=np.int64)
    k = 0
    while t > 0:
        lo, hi = 0, count[c]  # the last run starting at or before t
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if start[mid, c] <= t:
                lo = mid
            else:
                hi = mid
        kd, n = kind[lo, c], task[lo, c]
        if kd == _IDLE:
            t = start[lo, c] - 1
            continue
        if kd == _NONE:
            break
        seq[k], deliveries[k] = n, t
        k += 1
        if kd == _FIRST:
            break
        t, c = t - tau[kd, n], kd
    return seq[:k][::-1].copy(), deliveries[:k][::-1].copy()


def dp_schedule(scenario: Scenario, model: DpModel, reward: str = "exact",
                slotwise: bool = False) -> tuple[list[int], list[int], float]:
    """Solve the DP of Section V on the model's cycle durations.

    Parameters
    ----------
    scenario : Scenario
    model : DpModel
        Cycle durations, generation offsets and probabilities (:func:`dp_model`).
    reward : {"exact", "approx"}
        ``P (g - E[G_n]) (T - d + 1)`` or the paper's AoI gain
        ``P (g - g_prev) (T - d + 1)``.
    slotwise : bool
        Fill with the numpy reference (:func:`fill_slotwise`)
        instead of the compiled loop; the same result, far slower.

    Returns
    -------
    sequence : list of int
        Task order of the best schedule.
    deliveries : list of int
        The instants at which the DP assumes each cycle is delivered [slot].
    value : float
        The DP's total reward [slots^2].

    References
    ----------
    Recursion (18) and Proposition 3 of [1].
    """
    if slotwise:
        d = DpTables.of(scenario, model, reward)
        fill_slotwise(d)
        return _backtrack(d)
    d = DpTables.of(scenario, model, reward, tables=False)
    return _backtrack_runs(d, fill_compiled(d))


__all__ = ["DP_MODELS", "DpModel", "DpRuns", "DpTables", "check_dp_model", "dp_model",
           "dp_schedule", "dp_schedule_from", "fill_compiled", "fill_slotwise"]
