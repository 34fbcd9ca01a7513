"""Vectorized engine for the ``mean`` link: numpy over blocks of replications.

Under the paper's link (mean pathloss, deterministic rate) the timeline of a
replication is the plan's: every executed cycle starts, generates and
delivers at its planned instants, and only the sensing outcomes are random.
A replication reads its sensing uniforms in exactly the order the SimPy
model (:mod:`aoi_des.engines.des`) draws them: for each executed cycle in
plan order, one uniform per attempt in attempt order. Attempt k succeeds
iff ``u < p`` and the update succeeds iff one of its attempts does (eq.
(3)), i.e. iff the minimum of its uniforms is below ``p``; the AoI follows
from the outcomes by eq. (10). For the same root seed and replication index
both engines give identical integer totals, per task and in total (tests
assert it).

:func:`simulate_replications` (what :func:`aoi_des.engines.chunk.simulate_chunk`
runs) draws the uniforms of a range of replications block by block, as
the streams are defined (:mod:`aoi_des.engines.streams`: block ``b`` of
``B`` replications is one Generator whose ``n B`` uniforms, read as an
``(n, B)`` matrix, hold draw ``i`` of its replications in row ``i``). The
matrix is already draw-major, so each cycle's outcome is a reduction over a
few contiguous rows; a pass of a few blocks (:data:`PASS_DRAWS` uniforms)
is drawn and used while it is in cache. A task's outcomes are then packed
in 8-bit patterns, and its total and peak AoI read from 256-entry tables of
the plan (the kernel comment below). :func:`simulate_uniforms` and
:func:`simulate_tilted` take an (R, n) matrix of uniforms instead;
:func:`simulate_block` one sensing stream per replication.

The counters follow :mod:`aoi_des.engines.des`: cycles starting at or after
T are not executed (and draw nothing); an update is attempted when its
generation instant is ``<= T``, delivered when it is also successful and
its delivery instant is ``<= T``.

The SimPy model stays the reference, and the only engine for the
stochastic link models.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", eqs. (2)-(3) and (10).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, fields
from functools import cached_property
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from aoi_des.engines import streams
from aoi_des.engines.importance import DEFAULT_TARGET, Tilt, choose_tilt, failure_probabilities
from aoi_des.errors import SimulationError
from aoi_des.model.arrays import IntArray
from aoi_des.model.jit import kernel
from aoi_des.planning.schedule import check_plan

if TYPE_CHECKING:
    from aoi_des.planning.schedule import Plan

__all__ = ["PASS_DRAWS", "BlockTotals", "CompiledPlan", "all_success", "compile_plan",
           "draw_uniforms", "plan_tilt", "relevant_cycles", "simulate_block",
           "simulate_replications", "simulate_tilted", "simulate_uniforms"]


@dataclass(frozen=True)
class CompiledPlan:
    """The numbers of a plan the vectorized engine needs (small; cheap to pickle).

    Attributes
    ----------
    n_tasks : int
        ``N``.
    horizon : int
        ``T`` [slots].
    initial_age : int
        ``A_n(0)`` [slots].
    task, generation, delivery, attempts : ndarray of int64, shape (n,)
        Of the executed cycles (those starting before T), in plan order
        [slot for the instants].
    draw_probability : ndarray of float64, shape (n_draws,)
        ``p`` of each sensing draw (each cycle's ``p`` repeated ``omega`` times).
    cycle_probability : ndarray of float64, shape (n,)
        ``p`` of each executed cycle's attempts.
    draw_start : ndarray of int64, shape (n,)
        Index of each cycle's first draw.
    task_cycles : tuple of ndarray of int64
        Per task, the indices of its executed cycles.
    """

    n_tasks: int
    horizon: int
    initial_age: int
    task: IntArray
    generation: IntArray
    delivery: IntArray
    attempts: IntArray
    draw_probability: NDArray[np.float64]
    draw_start: IntArray
    task_cycles: tuple[IntArray, ...]
    cycle_probability: NDArray[np.float64]

    @cached_property
    def kernel(self) -> _Kernel:
        """The tables of the block kernel (built on first use; not pickled)."""
        return _kernel(self)

    def __getstate__(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)

    @property
    def n_draws(self) -> int:
        """Sensing uniforms per replication."""
        return int(self.draw_probability.size)

    @property
    def attempted(self) -> NDArray[np.bool_]:
        """Executed cycles whose sensing completes by T, shape (n,)."""
        return self.generation <= self.horizon


def compile_plan(plan: Plan) -> CompiledPlan:
    """Extract the executed cycles of a plan as arrays (checks the plan first)."""
    check_plan(plan)
    sc = plan.scenario
    T = sc.horizon_slots
    keep = [i for i, c in enumerate(plan.cycles) if c.start_slot < T]
    cycles = [plan.cycles[i] for i in keep]
    task = np.array([c.task for c in cycles], dtype=np.int64)
    attempts = np.array([c.attempts for c in cycles], dtype=np.int64)
    p = np.array([c.attempt_probability for c in cycles], dtype=np.float64)
    if plan.draw_starts:
        # A fleet's plan: each UAV reads its own segment of the uniforms
        # (aoi_des.planning.fleet); the draws of no executed cycle keep p = 1.
        draw_start = np.array([plan.draw_starts[i] for i in keep], dtype=np.int64)
        draws = np.ones(int(plan.n_draws or 0))
        for a, m, q in zip(draw_start.tolist(), attempts.tolist(), p.tolist(), strict=True):
            draws[a:a + m] = q
    else:
        draw_start = np.concatenate(([0], np.cumsum(attempts)[:-1])).astype(np.int64) \
            if cycles else np.zeros(0, dtype=np.int64)
        draws = np.repeat(p, attempts)
    return CompiledPlan(
        n_tasks=sc.n_tasks,
        horizon=T,
        initial_age=sc.timing.initial_age_slots,
        task=task,
        generation=np.array([c.generation_slot for c in cycles], dtype=np.int64),
        delivery=np.array([c.delivery_slot for c in cycles], dtype=np.int64),
        attempts=attempts,
        draw_probability=draws,
        draw_start=draw_start,
        task_cycles=tuple(np.flatnonzero(task == n) for n in range(sc.n_tasks)),
        cycle_probability=p,
    )


@dataclass(frozen=True)
class BlockTotals:
    """Per-replication totals of a block.

    Attributes
    ----------
    total_aoi : int64, shape (R,)
        Total AoI over tasks and ``t = 1..T`` [slots].
    task_aoi, peak_aoi : int64, shape (R, N)
        Total and peak AoI of each task [slots].
    attempted, successful, delivered : int64, shape (R,)
        Counters (see :mod:`aoi_des.engines.des`).
    log_weight : float64, shape (R,)
        Log likelihood ratio of the replication under importance sampling
        (:mod:`aoi_des.engines.importance`); 0 for naive sampling.
    """

    total_aoi: IntArray
    task_aoi: IntArray
    peak_aoi: IntArray
    attempted: IntArray
    successful: IntArray
    delivered: IntArray
    log_weight: NDArray[np.float64]


def draw_uniforms(compiled: CompiledPlan, sensing_rngs: Iterable[Any]) -> NDArray[np.float64]:
    """The sensing uniforms of a block, one row per replication, shape (R, n_draws).

    Each row is filled by one call ``rng.random(out=row)`` of a sensing
    stream (:class:`~aoi_des.engines.streams.SensingStream`, or any
    ``numpy.random.Generator``), which yields the same numbers as the SimPy
    model's one-by-one draws.
    """
    rngs = list(sensing_rngs)
    U = np.empty((len(rngs), compiled.n_draws))
    if compiled.n_draws:
        for k, rng in enumerate(rngs):
            rng.random(out=U[k])
    return U


# --------------------------------------------------------------------------- #
# The kernel: outcome patterns and their AoI tables
# --------------------------------------------------------------------------- #
# A task's AoI depends on its updates' outcomes only. Its updates delivered by
# T are cut into groups of 8 consecutive ones (plan order); a group's outcome
# is an 8-bit pattern x, and with G_in the generation instant of the freshest
# success before the group (-A(0) before any), eq. (10)'s sum over the group
# and its candidates for the peak are
#     sum_i s_i (g_i - G_prev(i)) (T - d_i + 1) = A[x] - G_in W[x],
#     peak = max(PI[x], DF[x] - G_in),  G_out = GL[x] if x else G_in,
# 256-entry tables of the group alone (W, DF: of its first success). So a
# replication costs a few table look-ups per group instead of a dozen
# passes over int64 arrays per update; a task with at most 8 updates
# delivered by T is two look-ups: its total and its peak.
_GROUP = 8
_NONE = np.int64(-(2**62))  # "no candidate" of a peak (any real candidate is larger)
#: Uniforms per pass of :func:`simulate_replications` (2 MiB of float64): a
#: pass's uniforms stay in a core's cache between their drawing and their use.
PASS_DRAWS = 2**18


@kernel
def _group_tables_kernel(generation: IntArray, delivery: IntArray, starts: IntArray, T: int,
                         none: int) -> tuple[IntArray, IntArray, IntArray, IntArray, IntArray]:
    """(A, W, PI, DF, GL) of the groups ``generation[starts[q]:starts[q + 1]]`` (and
    ``delivery``'s), shape (groups, 256): the comment above, over each group's 256 patterns."""
    # Pattern x's bit j says whether update j of the group succeeded; the
    # first success sets W and DF, later ones add to A and PI against the
    # generation G held before them (integer arithmetic: exact).
    n = starts.size - 1
    A = np.zeros((n, 256), dtype=np.int64)
    W = np.zeros((n, 256), dtype=np.int64)
    PI = np.full((n, 256), none, dtype=np.int64)
    DF = np.full((n, 256), none, dtype=np.int64)
    G = np.zeros((n, 256), dtype=np.int64)
    for q in range(n):
        lo, hi = starts[q], starts[q + 1]
        for x in range(256):
            first = True
            a, w_first, pi, df, held = 0, 0, none, none, 0
            for j in range(hi - lo):
                if (x >> j) & 1 == 0:
                    continue
                g, d = generation[lo + j], delivery[lo + j]
                w = T - d + 1
                if first:
                    w_first = w
                    a += g * w
                    if d >= 2:  # A(d - 1) is a candidate of the peak (t >= 1)
                        df = d - 1
                else:
                    a += (g - held) * w
                    if d >= 2 and d - 1 - held > pi:
                        pi = d - 1 - held
                held = g
                first = False
            A[q, x], W[q, x], PI[q, x], DF[q, x], G[q, x] = a, w_first, pi, df, held
    return A, W, PI, DF, G


@dataclass(frozen=True)
class _Kernel:
    """What the block kernel needs of a compiled plan (built once per plan and process).

    ``tables[:, r]`` are the tables of group (pattern row) ``r``, task ``k``'s
    groups being rows ``task_rows[k]:task_rows[k + 1]`` in plan order; for a
    task's first group ``G_in = -A(0)`` is folded in. The five tables are

    * ``total``: first group ``base - (A + a0 W)``, later ones ``A``;
    * ``weight``: ``W`` (later groups);
    * ``peak``: first group ``max(PI, DF + a0)`` (and ``T - G_out`` if it is
      the task's only group), later ones ``PI``;
    * ``first_peak``: ``DF`` (later groups);
    * ``freshest``: ``G_out`` (first group: ``-a0`` for no success) or ``GL``.

    The ``step_*`` arrays list the executed cycles whose outcome counts
    (attempted, with attempts), in plan order: the cycle, its first draw, its
    attempts, its ``p``, the row of its group's patterns and its bit there;
    row -1 for a cycle delivered after T (it counts as successful only).
    """

    tables: IntArray        # (5, n_groups, 256)
    task_rows: IntArray     # (N + 1,)
    step_cycle: IntArray
    step_draw: IntArray
    step_attempts: IntArray
    step_p: NDArray[np.float64]
    step_row: IntArray
    step_bit: IntArray

    @property
    def n_groups(self) -> int:
        """Pattern rows (groups of at most 8 updates of one task)."""
        return int(self.tables.shape[1])


def _kernel(cp: CompiledPlan) -> _Kernel:
    return _Kernel(*_kernel_arrays(cp.task, cp.generation, cp.delivery, cp.attempts,
                                   cp.draw_start, cp.cycle_probability, cp.n_tasks,
                                   cp.horizon, cp.initial_age, int(_NONE)))


@kernel
def _kernel_arrays(task: IntArray, generation: IntArray, delivery: IntArray, attempts: IntArray,
                   draw_start: IntArray, probability: NDArray[np.float64], n_tasks: int,
                   T: int, a0: int, none: int) -> tuple[Any, ...]:
    """The arrays of :class:`_Kernel`, in its field order, from a compiled plan's."""
    n = task.size
    # Relevant cycles (with attempts, delivered by T), counted per task.
    count = np.zeros(n_tasks, dtype=np.int64)
    for i in range(n):
        if attempts[i] >= 1 and delivery[i] <= T:
            count[task[i]] += 1
    task_rows = np.zeros(n_tasks + 1, dtype=np.int64)
    offset = np.zeros(n_tasks + 1, dtype=np.int64)
    for k in range(n_tasks):
        task_rows[k + 1] = task_rows[k] + (count[k] + _GROUP - 1) // _GROUP
        offset[k + 1] = offset[k] + count[k]
    # The relevant cycles task by task (each task's in plan order): group r is
    # cycles starts[r]..starts[r + 1] - 1 of that order, bit j of its patterns
    # its j-th cycle.
    n_rows = task_rows[n_tasks]
    cyc = np.empty(offset[n_tasks], dtype=np.int64)
    seen = np.zeros(n_tasks, dtype=np.int64)
    row = np.full(n, -1, dtype=np.int64)
    bit = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if attempts[i] >= 1 and delivery[i] <= T:
            k = task[i]
            j = seen[k]
            cyc[offset[k] + j] = i
            row[i] = task_rows[k] + j // _GROUP
            bit[i] = 1 << (j % _GROUP)
            seen[k] = j + 1
    starts = np.empty(n_rows + 1, dtype=np.int64)
    for k in range(n_tasks):
        for r in range(task_rows[k], task_rows[k + 1]):
            starts[r] = offset[k] + (r - task_rows[k]) * _GROUP
    starts[n_rows] = offset[n_tasks]
    A, W, PI, DF, GL = _group_tables_kernel(generation[cyc], delivery[cyc], starts, T, none)
    # A task's first group folds in G_in = -a0 (the _Kernel docstring).
    base = T * (T + 1) // 2 + a0 * T
    tables = np.empty((5, n_rows, 256), dtype=np.int64)
    for k in range(n_tasks):
        r0, r1 = task_rows[k], task_rows[k + 1]
        for r in range(r0, r1):
            for x in range(256):
                tables[1, r, x] = W[r, x]
                tables[3, r, x] = DF[r, x]
                if r == r0:
                    g_out = GL[r, x] if x != 0 else -a0
                    pk = max(PI[r, x], DF[r, x] + a0)
                    if r1 - r0 == 1:
                        pk = max(pk, T - g_out)
                    tables[0, r, x] = base - (A[r, x] + a0 * W[r, x])
                    tables[2, r, x] = pk
                    tables[4, r, x] = g_out
                else:
                    tables[0, r, x] = A[r, x]
                    tables[2, r, x] = PI[r, x]
                    tables[4, r, x] = GL[r, x]
    # The steps: executed cycles attempted by T with attempts, in plan order.
    n_steps = 0
    for i in range(n):
        if generation[i] <= T and attempts[i] >= 1:
            n_steps += 1
    step = np.empty(n_steps, dtype=np.int64)
    s = 0
    for i in range(n):
        if generation[i] <= T and attempts[i] >= 1:
            step[s] = i
            s += 1
    return (tables, task_rows, step, draw_start[step], attempts[step], probability[step],
            row[step], bit[step])


class _Out(NamedTuple):
    """Output arrays of the kernel, flat over replications (M)."""

    task_aoi: IntArray    # (N, M)
    peak: IntArray        # (N, M)
    total: IntArray
    successful: IntArray
    delivered: IntArray
    attempted: IntArray
    log_weight: NDArray[np.float64]

    @classmethod
    def empty(cls, n_tasks: int, size: int) -> _Out:
        # The integer columns are rows of one array: an allocation of 4 MiB or
        # more gets transparent huge pages (numpy asks for them), and its
        # first writes then fault once per 2 MiB instead of once per 4 KiB,
        # which on a virtual machine costs as much as the AoI kernel.
        N = n_tasks
        ints = np.empty((2 * N + 4, size), dtype=np.int64)
        return cls(ints[:N], ints[N:2 * N], ints[2 * N], ints[2 * N + 1], ints[2 * N + 2],
                   ints[2 * N + 3], np.empty(size))

    def part(self, cols: slice) -> _Out:
        """Views of the replications ``cols``."""
        return _Out(self.task_aoi[:, cols], self.peak[:, cols], self.total[cols],
                    self.successful[cols], self.delivered[cols], self.attempted[cols],
                    self.log_weight[cols])


def _block_totals(cp: CompiledPlan, kern: _Kernel, D: NDArray[np.float64], tilt: Tilt | None,
                  out: _Out) -> None:
    """The kernel on uniforms ``D`` of shape (m, n, W): row ``i`` of ``D[b]`` holds draw
    ``i`` of ``W`` replications; results into ``out`` (flat over the ``m W``
    replications).

    Naive (``tilt`` None): update ``i`` succeeds iff one of its draws
    ``u < p`` (eq. (3)), i.e. iff their minimum is. Under a tilt: row ``i``
    holds the cycle's one uniform ``v``, the update fails iff ``v < q~_i``
    and the log-weight is summed cycle by cycle in plan order, as the SimPy
    engine sums it.
    """
    task_aoi, peak, total, successful, delivered, _, log_w = out
    k = kern
    none = np.zeros(0)
    q, lf, ls = (none, none, none) if tilt is None else \
        (tilt.tilted, tilt.log_lr_fail, tilt.log_lr_success)
    _totals_kernel(D, tilt is None, q, lf, ls, k.step_cycle, k.step_draw, k.step_attempts,
                   k.step_p, k.step_row, k.step_bit, k.tables, k.task_rows, cp.horizon,
                   cp.initial_age, task_aoi, peak, total, successful, delivered, log_w)


@kernel
def _totals_kernel(D: NDArray[np.float64], naive: bool, tilted: NDArray[np.float64],
                   log_fail: NDArray[np.float64], log_success: NDArray[np.float64],
                   step_cycle: IntArray, step_draw: IntArray, step_attempts: IntArray,
                   step_p: NDArray[np.float64], step_row: IntArray, step_bit: IntArray,
                   tables: IntArray, task_rows: IntArray, T: int, a0: int,
                   task_aoi: IntArray, peak: IntArray, total: IntArray, successful: IntArray,
                   delivered: IntArray, log_w: NDArray[np.float64]) -> None:
    # Block by block: first the outcome patterns of its W replications (one
    # 8-bit pattern per group) and their log-weights, cycle by cycle over
    # contiguous rows of uniforms, each log-weight summed in plan order (the
    # SimPy engine's order of the same IEEE additions); then each
    # replication's task totals and peaks from its groups' tables (integer
    # arithmetic: exact).
    m, _, W = D.shape
    n_rows = tables.shape[1]
    pat = np.empty((n_rows, W), dtype=np.uint8)
    late = np.empty(W, dtype=np.int64)
    ok = np.empty(W, dtype=np.int64)
    lw = np.empty(W)
    any_ = np.empty(W, dtype=np.uint8)
    base = T * (T + 1) // 2 + a0 * T
    for b in range(m):
        pat[:] = 0
        late[:] = 0
        ok[:] = 0
        if naive:
            for s in range(step_cycle.size):
                # The update succeeds iff one of its attempts' uniforms is below p
                # (iff their minimum is).
                a, p, row, bit = step_draw[s], step_p[s], step_row[s], step_bit[s]
                for w in range(W):
                    any_[w] = D[b, a, w] < p
                for j in range(a + 1, a + step_attempts[s]):
                    for w in range(W):
                        any_[w] |= D[b, j, w] < p
                if row < 0:
                    for w in range(W):
                        late[w] += any_[w]
                else:
                    for w in range(W):
                        pat[row, w] += bit * any_[w]
                        ok[w] += any_[w]
        else:
            lw[:] = 0.0
            for i in range(tilted.size):
                q, lf, ls = tilted[i], log_fail[i], log_success[i]
                for w in range(W):
                    lw[w] += lf if D[b, i, w] < q else ls
            for s in range(step_cycle.size):
                i, row, bit = step_cycle[s], step_row[s], step_bit[s]
                q = tilted[i]
                if row < 0:
                    for w in range(W):
                        late[w] += D[b, i, w] >= q
                else:
                    for w in range(W):
                        hit = D[b, i, w] >= q
                        pat[row, w] += bit * hit
                        ok[w] += hit
        for w in range(W):
            r = b * W + w
            log_w[r] = 0.0 if naive else lw[w]
            tot = 0
            for k in range(task_rows.size - 1):
                r0, r1 = task_rows[k], task_rows[k + 1]
                if r0 == r1:
                    ta, pk = base, T + a0
                else:
                    x = pat[r0, w]
                    ta, pk = tables[0, r0, x], tables[2, r0, x]
                    if r1 - r0 > 1:
                        G = tables[4, r0, x]
                        for g in range(r0 + 1, r1):
                            x = pat[g, w]
                            ta -= tables[0, g, x] - G * tables[1, g, x]
                            pk = max(pk, max(tables[2, g, x], tables[3, g, x] - G))
                            if x != 0:
                                G = tables[4, g, x]
                        pk = max(pk, T - G)
                task_aoi[k, r] = ta
                peak[k, r] = pk
                tot += ta
            total[r] = tot
            delivered[r] = ok[w]
            successful[r] = ok[w] + late[w]


def _totals(cp: CompiledPlan, out: _Out, tilted: bool) -> BlockTotals:
    task_aoi, peak, total, successful, delivered, attempted, log_w = out
    R = successful.size
    attempted.fill(int(cp.attempted.sum()))
    return BlockTotals(
        total_aoi=total,
        task_aoi=task_aoi.T,
        peak_aoi=peak.T,
        attempted=attempted,
        successful=successful,
        delivered=delivered,
        log_weight=log_w if tilted else np.zeros(R),
    )


def simulate_uniforms(compiled: CompiledPlan, uniforms: NDArray[np.float64]) -> BlockTotals:
    """Totals of R replications from their sensing uniforms (naive sampling).

    Parameters
    ----------
    compiled : CompiledPlan
    uniforms : ndarray, shape (R, n_draws)
        Row r holds replication r's sensing draws (:func:`draw_uniforms`).

    Returns
    -------
    BlockTotals
        With zero log-weights.
    """
    cp = compiled
    U = np.asarray(uniforms, dtype=np.float64)
    if U.ndim != 2 or U.shape[1] != cp.n_draws:
        raise SimulationError("uniforms", U.shape, f"must have shape (R, {cp.n_draws})")
    # Draw-major work (free transpose when U came from streams.sensing_uniforms).
    out = _Out.empty(cp.n_tasks, U.shape[0])
    _block_totals(cp, cp.kernel, np.ascontiguousarray(U.T)[None], None, out)
    return _totals(cp, out, False)


def simulate_tilted(compiled: CompiledPlan, tilt: Tilt, uniforms: NDArray[np.float64]
                    ) -> BlockTotals:
    """Totals and log-weights of R replications under importance sampling.

    Parameters
    ----------
    compiled : CompiledPlan
    tilt : Tilt
        Of the executed cycles (:func:`plan_tilt`).
    uniforms : ndarray, shape (R, n)
        One uniform per executed cycle; update ``i`` fails iff ``v_i < q~_i``.

    Returns
    -------
    BlockTotals
        ``log_weight`` summed cycle by cycle in plan order, as the SimPy
        engine sums it.
    """
    cp = compiled
    V = np.asarray(uniforms, dtype=np.float64)
    n = cp.task.size
    if V.ndim != 2 or V.shape[1] != n or tilt.n_cycles != n:
        raise SimulationError("uniforms", V.shape, f"must have shape (R, {n}) with a tilt of "
                              f"{n} cycles")
    out = _Out.empty(cp.n_tasks, V.shape[0])
    _block_totals(cp, cp.kernel, np.ascontiguousarray(V.T)[None], tilt, out)
    return _totals(cp, out, True)


def simulate_replications(compiled: CompiledPlan, seed: int, start: int, stop: int,
                          tilt: Tilt | None = None) -> BlockTotals:
    """Totals of replications ``start..stop-1`` of root seed ``seed``, streams included.

    The uniforms are drawn block by block (:func:`aoi_des.engines.streams.fill_blocks`,
    ``max(1, PASS_DRAWS // (n B))`` blocks per pass) and go through the kernel
    while they are in cache. Blocks that the range covers in part are drawn
    whole and only their covered replications simulated, so the rows do not
    depend on where the range starts or stops.

    Parameters
    ----------
    compiled : CompiledPlan
    seed : int
        Root seed, ``>= 0``.
    start, stop : int
        Replication indices, ``0 <= start <= stop``.
    tilt : Tilt, optional
        Importance sampling (one uniform per executed cycle, :func:`simulate_tilted`).

    Returns
    -------
    BlockTotals
    """
    cp = compiled
    B = streams.BLOCK_SIZE
    n = cp.n_draws if tilt is None else tilt.n_cycles
    first = start // B
    last = -(-stop // B) if stop > start else first
    out = _Out.empty(cp.n_tasks, stop - start)
    per_pass = max(1, PASS_DRAWS // max(1, n * B))
    # A range inside one block, which it covers in part (a pool's order), reads the
    # process's kept copy of the block: the orders of one block share its draws.
    shared = last - first == 1 and stop - start < B
    buf = None if shared else np.empty((min(per_pass, last - first), n, B))
    for b in range(first, last, per_pass):
        if buf is None:
            D = streams.shared_block_uniforms(seed, b, n)[None]
        else:
            D = buf[:min(per_pass, last - b)]
            streams.fill_blocks(seed, b, D)
        # The kernel runs on the range's replications only (a pool's order runs
        # 50 of a block's 1024): the pass's first and last blocks in part, the
        # whole ones between them as one slab.
        lo, hi = max(start, b * B), min(stop, (b + D.shape[0]) * B)
        j0, j1 = lo // B - b, (hi - 1) // B - b
        c0, c1 = lo - (b + j0) * B, hi - (b + j1) * B
        pieces = [(j0, j0 + 1, c0, c1)] if j0 == j1 else \
            [(j0, j0 + 1, c0, B), (j0 + 1, j1, 0, B), (j1, j1 + 1, 0, c1)]
        for a, e, u, v in pieces:
            if e > a:
                o = (b + a) * B + u - start
                _block_totals(cp, cp.kernel, D[a:e, :, u:v], tilt,
                              out.part(slice(o, o + (e - a) * (v - u))))
    return _totals(cp, out, tilt is not None)


def plan_tilt(compiled: CompiledPlan, target: float = DEFAULT_TARGET) -> Tilt:
    """The automatic tilt of a plan's executed cycles (``importance.choose_tilt``).

    The cycles whose outcome matters are those with attempts that deliver by ``T``.
    """
    q = failure_probabilities(compiled.cycle_probability, compiled.attempts)
    return choose_tilt(q, relevant_cycles(compiled), target)


def relevant_cycles(compiled: CompiledPlan) -> NDArray[np.bool_]:
    """Executed cycles whose outcome changes the AoI: with attempts, delivered by ``T``."""
    return np.asarray((compiled.attempts >= 1) & (compiled.delivery <= compiled.horizon))


def all_success(compiled: CompiledPlan) -> BlockTotals:
    """The one outcome with every possible update successful (those with ``p > 0``).

    Under the mean link it is deterministic: the baseline of the importance
    estimator's control variate and of the naive estimator's diagnostic.
    """
    return simulate_uniforms(compiled, np.zeros((1, compiled.n_draws)))


def simulate_block(plan: Plan | CompiledPlan, sensing_rngs: Iterable[Any]) -> BlockTotals:
    """Totals of a block of replications under the ``mean`` link.

    Parameters
    ----------
    plan : Plan or CompiledPlan
    sensing_rngs : iterable of SensingStream or numpy.random.Generator
        One sensing stream per replication, in block order.

    Returns
    -------
    BlockTotals
    """
    cp = plan if isinstance(plan, CompiledPlan) else compile_plan(plan)
    return simulate_uniforms(cp, draw_uniforms(cp, sensing_rngs))
