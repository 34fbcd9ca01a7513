"""Scheduling the update cycles over the horizon (Section V of the paper).

Three policies produce a :class:`~aoi_des.plan.Plan`:

``dp``
    The paper's dynamic program over start slots (recursion (13) with the
    preamble and contradictory action sets). Its model keeps the paper's
    independence assumption: every cycle of task n lasts ``tau_n`` slots,
    computed once from a reference start position (the point of best SNR in
    the envelope, where transmission flights end) -- except the first cycle,
    computed from the UAV's real start. The cells are the instants
    ``t = 0..T`` at which the UAV is free; cell t holds the best total
    reward of a schedule whose last cycle ends at t, reached either by
    leaving the UAV idle one slot (the recursion's first branch) or by a
    cycle of some task n started at ``t - tau_n`` (second branch: the
    contradictory actions are exactly those overlapping that cycle).
    *Interpretation.* A cycle's reward depends on the task's previous
    update, hence on earlier choices, which a DP over start slots does not
    see. aoi-des carries along each cell's best path the per-task state
    (the expected generation instant ``E[G_n]``, or the last generation
    instant for the paper's reward) and evaluates the reward with the state
    of the predecessor cell -- the usual "best path state" approximation;
    the DP is then exact for its model only when the rewards do not depend
    on the state. The reward is ``P (g - E[G_n]) (T - d + 1)`` (exact
    reduction of the expected total AoI) or, with ``dp_reward = "approx"``,
    the paper's AoI gain ``P (g - g_prev) (T - d + 1)``. The cost is
    O(N T) cells-times-tasks.
``greedy``
    At each decision, the task with the largest ``G_avg`` from the UAV's
    actual position and the tasks' actual ages (the paper's greedy baseline).
``random``
    A uniformly random task each cycle, from a seeded generator (the
    paper's random baseline).

Whatever the policy, the task order is then **materialized** along the
continuous trajectory (:func:`materialize`): each cycle starts where and when
the previous ended and is re-optimized there; a cycle that cannot deliver by
T is dropped. The DP's assumed delivery instants stay in the plan
(``Plan.assumed_delivery_slots``) to measure the cost of its independence
assumption.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np

from aoi_des.model import aoi
from aoi_des.planning.cycle import optimize_cycle
from aoi_des.errors import AoiDesError, InfeasibleError
from aoi_des.config.link import best_snr_in_envelope
from aoi_des.planning.schedule import Cycle, Plan
from aoi_des.config.scenario import Scenario

POLICIES = ("dp", "greedy", "random")


@dataclass
class _State:
    """Per-task state while materializing: expected and last generation instants."""

    expected_generation: list[float]
    last_generation: list[float]

    @classmethod
    def initial(cls, scenario: Scenario) -> _State:
        g0 = -float(scenario.timing.initial_age_slots)
        n = scenario.n_tasks
        return cls([g0] * n, [g0] * n)

    def previous(self, task: int, reward: str) -> float:
        return self.expected_generation[task] if reward == "exact" else self.last_generation[task]

    def update(self, c: Cycle) -> None:
        P = c.success_probability
        e = self.expected_generation[c.task]
        self.expected_generation[c.task] = P * c.generation_slot + (1 - P) * e
        self.last_generation[c.task] = float(c.generation_slot)


def _start(scenario: Scenario) -> np.ndarray:
    return np.asarray(scenario.uav.start_m, dtype=float)


def materialize(
    scenario: Scenario, sequence: Sequence[int], *, cycle_method: str | None = None,
    reward: str | None = None,
) -> tuple[list[Cycle], int]:
    """Run a task order along the continuous trajectory.

    Each cycle starts at the previous cycle's delivery instant and position
    and is re-optimized there (its ``G_avg`` uses the task's actual previous
    generation). Cycles that cannot deliver by T are dropped; the rest of
    the order is still tried (a shorter cycle may fit).

    Returns
    -------
    cycles, dropped : list of Cycle, int
    """
    reward = reward or scenario.planner.dp_reward
    state = _State.initial(scenario)
    pos, t = _start(scenario), 0
    cycles: list[Cycle] = []
    dropped = 0
    for n in sequence:
        if not 0 <= int(n) < scenario.n_tasks:
            raise AoiDesError(f"task index {n} out of range 0..{scenario.n_tasks - 1}")
        c = optimize_cycle(scenario, int(n), pos, t, state.previous(int(n), reward),
                           method=cycle_method)
        if c is None:
            dropped += 1
            continue
        cycles.append(c)
        state.update(c)
        pos, t = c.end_position_m, c.delivery_slot
    return cycles, dropped


def _greedy(scenario: Scenario, cycle_method: str | None, reward: str) -> list[Cycle]:
    state = _State.initial(scenario)
    pos, t = _start(scenario), 0
    out: list[Cycle] = []
    while True:
        best: Cycle | None = None
        for n in range(scenario.n_tasks):
            c = optimize_cycle(scenario, n, pos, t, state.previous(n, reward), method=cycle_method)
            if c is not None and (best is None or c.average_gain > best.average_gain):
                best = c
        if best is None:
            return out
        out.append(best)
        state.update(best)
        pos, t = best.end_position_m, best.delivery_slot


def _random(scenario: Scenario, seed: int | None, cycle_method: str | None, reward: str
            ) -> list[Cycle]:
    rng = np.random.default_rng(seed)
    state = _State.initial(scenario)
    pos, t = _start(scenario), 0
    out: list[Cycle] = []
    while True:
        n = int(rng.integers(scenario.n_tasks))
        c = optimize_cycle(scenario, n, pos, t, state.previous(n, reward), method=cycle_method)
        if c is None:
            # The drawn task no longer fits; the plan ends when none does.
            fits = [optimize_cycle(scenario, m, pos, t, state.previous(m, reward),
                                   method=cycle_method) for m in range(scenario.n_tasks) if m != n]
            if not any(f is not None for f in fits):
                return out
            continue
        out.append(c)
        state.update(c)
        pos, t = c.end_position_m, c.delivery_slot


@dataclass(frozen=True)
class DpModel:
    """The DP's cycle model (the paper's independence assumption, Section V).

    Cycles of task n started from "class" m last ``duration[m, n]`` slots,
    generate their update ``generation_offset[m, n]`` slots after their
    start and succeed with ``probability[m, n]``. With the paper's model
    (``kind="reference"``) there is one class: every cycle starts from the
    same reference position. With ``kind="pairwise"`` class m is "the
    previous cycle was of task m" and the cycle starts where a cycle of m
    ends. ``first_*`` (shape (N,)) are the cycles from the UAV's start.
    """

    kind: str
    duration: np.ndarray
    generation_offset: np.ndarray
    probability: np.ndarray
    first_duration: np.ndarray
    first_generation_offset: np.ndarray
    first_probability: np.ndarray
    reference_m: np.ndarray


DP_MODELS = ("reference", "pairwise")


def _cycle_figures(scenario: Scenario, n: int, pos: np.ndarray, cycle_method: str | None
                   ) -> tuple[float, float, float, np.ndarray | None]:
    g0 = -float(scenario.timing.initial_age_slots)
    c = optimize_cycle(scenario, n, pos, 0, g0, method=cycle_method)
    if c is None:
        return np.inf, np.inf, 0.0, None
    return float(c.duration_slots), float(c.sensing_slots), c.success_probability, c.end_position_m


def dp_model(scenario: Scenario, cycle_method: str | None = None, kind: str = "reference"
             ) -> DpModel:
    """Build the DP's cycle model.

    The reference position of the paper's model is where transmissions end:
    the centroid of the end points of one cycle of each task started at the
    point of best SNR (the paper argues these end points are similar, which
    is what justifies the independence assumption).
    """
    if kind not in DP_MODELS:
        raise AoiDesError(f"unknown DP model {kind!r} (choose from {', '.join(DP_MODELS)})")
    N = scenario.n_tasks
    _, best = best_snr_in_envelope(scenario)
    ends = [_cycle_figures(scenario, n, best, cycle_method)[3] for n in range(N)]
    ends_ok = [e for e in ends if e is not None]
    ref = np.mean(ends_ok, axis=0) if ends_ok else np.asarray(best)
    first = [_cycle_figures(scenario, n, _start(scenario), cycle_method) for n in range(N)]
    starts = [ref] if kind == "reference" else [e if e is not None else ref for e in ends]
    figs = [[_cycle_figures(scenario, n, st, cycle_method) for n in range(N)] for st in starts]

    def arr(rows: list[list[tuple[float, float, float, Any]]], i: int) -> np.ndarray:
        return np.array([[r[i] for r in row] for row in rows], dtype=float)

    return DpModel(kind, arr(figs, 0), arr(figs, 1), arr(figs, 2),
                   arr([first], 0)[0], arr([first], 1)[0], arr([first], 2)[0], np.asarray(ref))


def _fill_slotwise(d: dict) -> None:
    """The DP recursion one instant at a time (reference for :func:`_fill_blocked`)."""
    T, N, M = d["T"], d["N"], d["M"]
    V, state, back_task, back_t, back_c = d["V"], d["state"], d["back_task"], d["back_t"], \
        d["back_c"]
    ok, tau, Ts, P = d["ok"], d["tau"], d["Ts"], d["P"]
    ftau, fTs, fP, g0, exact = d["ftau"], d["fTs"], d["fP"], d["g0"], d["exact"]
    kind = d["kind"]
    mm, nn = np.meshgrid(np.arange(M), np.arange(N), indexing="ij")
    classes = np.arange(M)
    if kind == "pairwise":
        # A cycle of task n always lands in class n: reduce over the origin m.
        def reduce(cand: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            m_best = np.argmax(cand, axis=0)  # (N,)
            return cand[m_best, np.arange(N)], m_best, np.arange(N)
    else:
        # One class: reduce over every (m = 0, n).
        def reduce(cand: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            n_best = int(np.argmax(cand[0]))
            return (np.array([cand[0, n_best]]), np.array([0]), np.array([n_best]))
    started = False
    for t in range(1, T + 1):
        first = ftau == t
        if not (started or first.any()):
            continue
        started = True
        # Candidates (m, n): a cycle of n started at u = t - tau[m, n] in class m.
        u = t - tau
        valid = ok & (u >= 1)
        uu = np.where(valid, u, 0)
        prev = state[uu, mm, nn]
        cand = np.where(valid, V[uu, mm] + P * (uu + Ts - prev) * (T - t + 1), -np.inf)
        val, from_c, task = reduce(cand)  # per destination class
        from_t = uu[from_c, task]
        # The first cycle, from the UAV's start (instant 0).
        fval = np.where(first, fP * (fTs - g0) * (T - t + 1), -np.inf)
        if kind == "pairwise":
            fv = fval
            ftask = np.arange(N)
        else:
            k = int(np.argmax(fval))
            fv, ftask = fval[[k]], np.array([k])
        use_first = fv > val
        val = np.where(use_first, fv, val)
        task = np.where(use_first, ftask, task)
        from_t = np.where(use_first, 0, from_t)
        from_c = np.where(use_first, -1, from_c)
        # The idle branch: wait one slot in the same class.
        idle = (V[t - 1] > val) if t >= 2 else np.zeros(M, dtype=bool)
        val = np.where(idle, V[t - 1], val)
        task = np.where(idle, -1, task)
        from_t = np.where(idle, t - 1, from_t)
        from_c = np.where(idle, classes, from_c)
        reach = np.isfinite(val)
        if not reach.any():
            continue
        V[t] = val
        back_task[t] = np.where(reach, task, -2)
        back_t[t] = from_t
        back_c[t] = from_c
        src = np.maximum(from_c, 0)
        state[t] = np.where((from_c >= 0)[:, None], state[from_t, src], g0)
        moved = reach & (task >= 0)
        if moved.any():
            c_idx = np.flatnonzero(moved)
            n_idx = task[c_idx]
            fc = from_c[c_idx]
            is_first = fc < 0
            fc0 = np.maximum(fc, 0)
            p_n = np.where(is_first, fP[n_idx], P[fc0, n_idx])
            g = np.where(is_first, fTs[n_idx], from_t[c_idx] + Ts[fc0, n_idx])
            e = np.where(is_first, g0, state[from_t[c_idx], fc0, n_idx])
            state[t, c_idx, n_idx] = p_n * g + (1 - p_n) * e if exact else g


def _fill_blocked(d: dict) -> None:
    """The DP recursion over blocks of instants shorter than the shortest cycle.

    A cycle lasts at least ``tau_min`` slots, so every cycle ending in the
    block ``[b0, b0 + tau_min)`` starts before ``b0``: the candidates of the
    whole block are computed at once from final cells; the idle branch is
    then a running maximum within the block. States are stored at the cells
    where a cycle ends; an idle cell points (``anchor``) to the last of them
    in its class. Same cells, values and choices as :func:`_fill_slotwise`
    (ties go to the cycle over the idle branch in both).
    """
    T, N, M = d["T"], d["N"], d["M"]
    V, state, back_task, back_t, back_c = d["V"], d["state"], d["back_task"], d["back_t"], \
        d["back_c"]
    ok, tau, Ts, P = d["ok"], d["tau"], d["Ts"], d["P"]
    ftau, fTs, fP, g0, exact = d["ftau"], d["fTs"], d["fP"], d["g0"], d["exact"]
    pairwise = d["kind"] == "pairwise"
    anchor = np.zeros((T + 1, M), dtype=np.int64)
    tau_min = int(min(tau[ok].min() if ok.any() else T + 1,
                      ftau[ftau > 0].min() if (ftau > 0).any() else T + 1))
    tau_min = max(tau_min, 1)
    mm, nn = np.meshgrid(np.arange(M), np.arange(N), indexing="ij")
    b0 = 1
    while b0 <= T:
        b1 = min(b0 + tau_min, T + 1)
        t = np.arange(b0, b1)
        L = len(t)
        u = t[:, None, None] - tau[None]                      # (L, M, N)
        valid = ok[None] & (u >= 1)
        uu = np.where(valid, u, 0)
        A = anchor[uu, mm[None]]                              # where the origin's state is
        prev = state[A, mm[None], nn[None]]
        w = (T - t + 1)[:, None, None]
        cand = np.where(valid, V[uu, mm[None]] + P[None] * (uu + Ts[None] - prev) * w, -np.inf)
        fval = np.where(ftau[None, :] == t[:, None], fP[None] * (fTs[None] - g0)
                        * (T - t + 1)[:, None], -np.inf)     # (L, N)
        if pairwise:
            m_best = np.argmax(cand, axis=1)                  # (L, N)
            best = np.take_along_axis(cand, m_best[:, None, :], axis=1)[:, 0, :]
            task = np.broadcast_to(np.arange(N), (L, N)).copy()
            from_c = m_best
            from_t = np.take_along_axis(uu, m_best[:, None, :], axis=1)[:, 0, :]
            use_first = fval > best
            best = np.where(use_first, fval, best)
        else:
            flat = cand[:, 0, :]
            n_best = np.argmax(flat, axis=1)
            best = flat[np.arange(L), n_best][:, None]
            task = n_best[:, None].copy()
            from_c = np.zeros((L, 1), dtype=np.int64)
            from_t = uu[np.arange(L), 0, n_best][:, None]
            k = np.argmax(fval, axis=1)
            fv = fval[np.arange(L), k][:, None]
            use_first = fv > best
            best = np.where(use_first, fv, best)
            task = np.where(use_first, k[:, None], task)
        from_t = np.where(use_first, 0, from_t)
        from_c = np.where(use_first, -1, from_c)
        # Idle branch: V[t] = max(V[t-1], best[t]); the cycle wins ties.
        prev_v = V[b0 - 1] if b0 >= 2 else np.full(M, -np.inf)
        run = np.maximum.accumulate(np.vstack([prev_v[None], best]), axis=0)
        before = run[:-1]                                     # max up to t - 1
        is_new = np.isfinite(best) & (best >= before)
        if b0 == 1:
            is_new[0] = np.isfinite(best[0])
        val = run[1:]
        V[b0:b1] = val
        reach = np.isfinite(val)
        back_task[b0:b1] = np.where(is_new, task, np.where(reach, -1, -2))
        back_t[b0:b1] = np.where(is_new, from_t, t[:, None] - 1)
        back_c[b0:b1] = np.where(is_new, from_c, np.arange(M)[None])
        idx = np.where(is_new, np.arange(L)[:, None], -1)
        last = np.maximum.accumulate(idx, axis=0)
        anchor[b0:b1] = np.where(last >= 0, b0 + last, anchor[b0 - 1][None])
        # States of the new cells: the origin's state with the task updated.
        li, ci = np.nonzero(is_new)
        if len(li):
            ft, fc, n = from_t[li, ci], from_c[li, ci], task[li, ci]
            first = fc < 0
            fc0 = np.maximum(fc, 0)
            src = np.where(first[:, None], g0, state[anchor[ft, fc0], fc0])
            p_n = np.where(first, fP[n], P[fc0, n])
            g = np.where(first, fTs[n], ft + Ts[fc0, n])
            e = src[np.arange(len(li)), n]
            src[np.arange(len(li)), n] = p_n * g + (1 - p_n) * e if exact else g
            state[b0 + li, ci] = src
        b0 = b1
    d["anchor"] = anchor


def dp_schedule(scenario: Scenario, model: DpModel, reward: str = "exact",
                slotwise: bool = False) -> tuple[list[int], list[int], float]:
    """Solve the DP of Section V on the model's cycle durations.

    Cells are (instant t, class m): the UAV is free at t and its last cycle
    left it in class m (one class for the paper's model). Each cell keeps
    the best total reward and the per-task state along its best path.

    Returns
    -------
    sequence : list of int
        Task order of the best schedule.
    deliveries : list of int
        The instants at which the DP assumes each cycle is delivered.
    value : float
        The DP's total reward [slots^2].
    """
    T = scenario.horizon_slots
    N = scenario.n_tasks
    M = model.duration.shape[0]
    g0 = -float(scenario.timing.initial_age_slots)
    exact = reward == "exact"
    V = np.full((T + 1, M), -np.inf)
    state = np.full((T + 1, M, N), g0)
    back_task = np.full((T + 1, M), -2, dtype=np.int64)  # -1 idle, -2 unreachable
    back_t = np.zeros((T + 1, M), dtype=np.int64)
    back_c = np.zeros((T + 1, M), dtype=np.int64)
    ok = np.isfinite(model.duration)
    tau = np.where(ok, model.duration, T + 1).astype(np.int64)  # (M, N)
    Ts = np.where(ok, model.generation_offset, 0.0)
    P = model.probability
    f_ok = np.isfinite(model.first_duration)
    ftau = np.where(f_ok, model.first_duration, -1).astype(np.int64)
    fTs = np.where(f_ok, model.first_generation_offset, 0.0)
    fP = model.first_probability
    d = dict(T=T, N=N, M=M, V=V, state=state, back_task=back_task, back_t=back_t,
             back_c=back_c, ok=ok, tau=tau, Ts=Ts, P=P, ftau=ftau, fTs=fTs, fP=fP, g0=g0,
             exact=exact, kind=model.kind)
    (_fill_slotwise if slotwise else _fill_blocked)(d)
    if not np.isfinite(V).any():
        return [], [], 0.0
    t_end, c_end = np.unravel_index(int(np.argmax(V)), V.shape)
    seq: list[int] = []
    deliveries: list[int] = []
    t, c = int(t_end), int(c_end)
    while t > 0:
        bt = int(back_task[t, c])
        if bt >= 0:
            seq.append(bt)
            deliveries.append(t)
        t, c = int(back_t[t, c]), int(back_c[t, c])
        if c < 0:
            break
    return seq[::-1], deliveries[::-1], float(V[t_end, c_end])


def plan(
    scenario: Scenario, policy: str = "dp", seed: int | None = None, *,
    cycle_method: str | None = None, dp_reward: str | None = None,
    sequence: Sequence[int] | None = None, dp_model_kind: str | None = None,
) -> Plan:
    """Plan the update cycles of a scenario.

    Parameters
    ----------
    scenario : Scenario
    policy : {"dp", "greedy", "random", "sequence"}
        Scheduling policy (``"sequence"`` materializes the given ``sequence``).
    seed : int, optional
        Seed of the ``random`` policy (default 0).
    cycle_method : {"paper", "brute-force"}, optional
        One-cycle optimizer; default ``scenario.planner.cycle_method``.
    dp_reward : {"exact", "approx"}, optional
        Reward used by ``dp`` and previous-generation reference of the
        cycles' ``G_avg``; default ``scenario.planner.dp_reward``.
    sequence : sequence of int, optional
        Task order for ``policy="sequence"``.
    dp_model_kind : {"reference", "pairwise"}, optional
        The DP's cycle model; default ``scenario.planner.dp_model``.

    Returns
    -------
    Plan
        Empty, with ``reason`` set, when no cycle can be delivered by T.
    """
    if policy not in (*POLICIES, "sequence"):
        raise AoiDesError(f"unknown policy {policy!r} (choose from {', '.join(POLICIES)})")
    reward = dp_reward or scenario.planner.dp_reward
    if reward not in ("exact", "approx"):
        raise AoiDesError(f"unknown dp_reward {reward!r} (exact, approx)")
    t0 = time.perf_counter()
    assumed: list[int] = []
    dropped = 0
    if policy == "dp":
        model = dp_model(scenario, cycle_method, dp_model_kind or scenario.planner.dp_model)
        seq, assumed_all, _ = dp_schedule(scenario, model, reward)
        cycles, dropped = materialize(scenario, seq, cycle_method=cycle_method, reward=reward)
        assumed = assumed_all[: len(cycles)] if not dropped else _align(seq, assumed_all, cycles)
    elif policy == "greedy":
        cycles = _greedy(scenario, cycle_method, reward)
    elif policy == "random":
        seed = 0 if seed is None else int(seed)
        cycles = _random(scenario, seed, cycle_method, reward)
    else:
        if sequence is None:
            raise AoiDesError("policy 'sequence' needs a sequence of task indices")
        cycles, dropped = materialize(scenario, list(sequence), cycle_method=cycle_method,
                                      reward=reward)
    if policy != "dp":
        assumed = [c.delivery_slot for c in cycles]
    reason = ""
    if not cycles:
        reason = (f"no update cycle fits in the horizon T = {scenario.horizon_slots} slots "
                  f"({scenario.horizon_slots * scenario.timing.slot_s:g} s): every task's "
                  "shortest cycle ends after T")
    elif dropped:
        reason = f"{dropped} cycle(s) of the order could not be delivered by T and were dropped"
    return Plan(scenario=scenario, policy=policy, cycles=tuple(cycles),
                assumed_delivery_slots=tuple(assumed), seed=seed if policy == "random" else None,
                reason=reason, planning_time_s=time.perf_counter() - t0, dropped_cycles=dropped)


def _align(seq: Sequence[int], assumed: Sequence[int], cycles: Sequence[Cycle]) -> list[int]:
    # Pair each materialized cycle with the DP's assumed delivery of the same
    # position in the order (dropped cycles are skipped in order).
    out: list[int] = []
    j = 0
    for n, d in zip(seq, assumed, strict=True):
        if j < len(cycles) and cycles[j].task == n:
            out.append(d)
            j += 1
    while len(out) < len(cycles):
        out.append(cycles[len(out)].delivery_slot)
    return out


def expected_total_aoi(plan: Plan, method: str = "exact", per_task: bool = False
                       ) -> float | np.ndarray:
    """Expected total AoI of a plan, ``sum_n sum_{t=1}^T E[A_n(t)]`` [slots].

    Parameters
    ----------
    plan : Plan
    method : {"exact", "approx"}
        The exact recursion of Section II-D, or the paper's P~1
        approximation (see :mod:`aoi_des.aoi`).
    per_task : bool
        Return the (N,) per-task totals instead of their sum.
    """
    if method not in ("exact", "approx"):
        raise AoiDesError(f"unknown method {method!r} (exact, approx)")
    sc = plan.scenario
    a = plan.arrays()
    if not plan.cycles:
        a = {k: np.zeros(0, dtype=np.int64) for k in ("task", "generation_slot", "delivery_slot")}
        a["success_probability"] = np.zeros(0)
    per = aoi.per_task_expected_total_aoi(
        a["task"], a["generation_slot"], a["delivery_slot"], a["success_probability"],
        sc.n_tasks, sc.horizon_slots, initial_age=sc.timing.initial_age_slots,
        method=cast(Literal["exact", "approx"], method))
    return np.asarray(per, dtype=float) if per_task else float(np.sum(per))


def exhaustive_search(scenario: Scenario, *, cycle_method: str | None = None,
                      max_cycles: int = 12) -> tuple[list[int], float, int]:
    """Best task order by exhaustive search (small instances only).

    Enumerates every task order (depth-first, each cycle materialized and
    re-optimized, an order ending when no task fits or at ``max_cycles``)
    and returns the one with the smallest exact expected total AoI.

    Returns
    -------
    sequence, value, n_orders : list of int, float, int
    """
    if scenario.n_tasks > 4:
        raise InfeasibleError(f"exhaustive search is for N <= 4 tasks, not {scenario.n_tasks}")
    reward = scenario.planner.dp_reward
    best: tuple[list[int], float] = ([], np.inf)
    count = 0

    def value(cycles: list[Cycle]) -> float:
        p = Plan(scenario, "sequence", tuple(cycles))
        return float(expected_total_aoi(p))

    def dfs(prefix: list[int], cycles: list[Cycle], state: _State, pos: np.ndarray, t: int
            ) -> None:
        nonlocal best, count
        extended = False
        if len(cycles) < max_cycles:
            for n in range(scenario.n_tasks):
                c = optimize_cycle(scenario, n, pos, t, state.previous(n, reward),
                                   method=cycle_method)
                if c is None:
                    continue
                extended = True
                st = _State(list(state.expected_generation), list(state.last_generation))
                st.update(c)
                dfs([*prefix, n], [*cycles, c], st, c.end_position_m, c.delivery_slot)
        if not extended:
            count += 1
            v = value(cycles)
            if v < best[1]:
                best = (prefix, v)

    dfs([], [], _State.initial(scenario), _start(scenario), 0)
    return best[0], best[1], count


__all__ = ["POLICIES", "dp_model", "dp_schedule", "exhaustive_search", "expected_total_aoi",
           "materialize", "plan"]


def expected_aoi_path(plan: Plan) -> np.ndarray:
    """Expected age ``E[A_n(t)]`` of every task at t = 1..T, shape (N, T) [slots] (for plots)."""
    sc = plan.scenario
    a = plan.arrays()
    out = np.empty((sc.n_tasks, sc.horizon_slots))
    for n in range(sc.n_tasks):
        sel = a["task"] == n if plan.cycles else np.zeros(0, dtype=bool)
        g = a["generation_slot"][sel] if plan.cycles else np.zeros(0, dtype=np.int64)
        d = a["delivery_slot"][sel] if plan.cycles else np.zeros(0, dtype=np.int64)
        p = a["success_probability"][sel] if plan.cycles else np.zeros(0)
        out[n] = aoi.aoi_path_expected(g, d, p, sc.horizon_slots,
                                       initial_age=sc.timing.initial_age_slots)
    return out
