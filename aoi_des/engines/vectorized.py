"""Vectorized engine for the ``mean`` link: numpy over a block of replications.

Under the paper's link (mean pathloss, deterministic rate) the timeline of a
replication is the plan's: every executed cycle starts, generates and
delivers at its planned instants, and only the sensing outcomes are random.
A block of R replications is therefore an (R, n_draws) matrix of uniforms,
one row per replication, drawn from each replication's sensing stream in
exactly the order the SimPy model (:mod:`aoi_des.des`) draws them: for each
executed cycle in plan order, one uniform per attempt in attempt order.
Attempt k succeeds iff ``u < p`` and the update succeeds iff one of its
attempts does (eq. (3)); the AoI then follows from the (R, n_updates)
success matrix of each task by :func:`aoi_des.aoi.total_aoi_sample_paths`.
For the same root seed and replication index both engines give identical
integer totals, per task and in total (a test asserts it). The runner
(:func:`aoi_des.montecarlo.simulate_chunk`) fills the uniform matrix with
:func:`aoi_des.montecarlo.sensing_uniforms`, which computes a block of
streams at once; :func:`simulate_block` takes one Generator per replication.

The counters follow :mod:`aoi_des.des`: cycles starting at or after T are
not executed (and draw nothing); an update is attempted when its generation
instant is ``<= T``, delivered when it is also successful and its delivery
instant is ``<= T``.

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
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from aoi_des.engines.importance import DEFAULT_TARGET, Tilt, choose_tilt, failure_probabilities
from aoi_des.errors import SimulationError
from aoi_des.model import aoi
from aoi_des.model.arrays import IntArray
from aoi_des.planning.schedule import check_plan

if TYPE_CHECKING:
    from aoi_des.planning.schedule import Plan

__all__ = ["BlockTotals", "CompiledPlan", "all_success", "compile_plan", "draw_uniforms",
           "plan_tilt", "relevant_cycles", "simulate_block", "simulate_tilted", "simulate_uniforms"]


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
    cycles = [c for c in plan.cycles if c.start_slot < T]
    task = np.array([c.task for c in cycles], dtype=np.int64)
    attempts = np.array([c.attempts for c in cycles], dtype=np.int64)
    p = np.array([c.attempt_probability for c in cycles], dtype=np.float64)
    draw_start = np.concatenate(([0], np.cumsum(attempts)[:-1])).astype(np.int64) \
        if cycles else np.zeros(0, dtype=np.int64)
    return CompiledPlan(
        n_tasks=sc.n_tasks,
        horizon=T,
        initial_age=sc.timing.initial_age_slots,
        task=task,
        generation=np.array([c.generation_slot for c in cycles], dtype=np.int64),
        delivery=np.array([c.delivery_slot for c in cycles], dtype=np.int64),
        attempts=attempts,
        draw_probability=np.repeat(p, attempts),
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


def draw_uniforms(compiled: CompiledPlan, sensing_rngs: Iterable[np.random.Generator]
                  ) -> NDArray[np.float64]:
    """The sensing uniforms of a block, one row per replication, shape (R, n_draws).

    Each row is filled by one call ``rng.random(out=row)``, which yields the
    same numbers as the SimPy model's one-by-one draws.
    """
    rngs = list(sensing_rngs)
    U = np.empty((len(rngs), compiled.n_draws))
    if compiled.n_draws:
        for k, rng in enumerate(rngs):
            rng.random(out=U[k])
    return U


def _peak(generation: IntArray, delivery: IntArray, success: NDArray[np.bool_], horizon: int,
          initial_age: int) -> IntArray:
    """Peak AoI of one task for R replications, shape (R,) [slots].

    Same candidates as :func:`aoi_des.aoi.peak_aoi_sample_path`: the age
    just before each successful delivery (``A(d_i - 1)``, when ``d_i >= 2``)
    and ``A(T)``.
    """
    R = success.shape[0]
    G = np.full(R, -initial_age, dtype=np.int64)
    peak = np.full(R, np.iinfo(np.int64).min, dtype=np.int64)
    for i in range(int(np.searchsorted(delivery, horizon, side="right"))):
        s = success[:, i]
        if delivery[i] >= 2:
            peak = np.where(s, np.maximum(peak, delivery[i] - 1 - G), peak)
        G = np.where(s, generation[i], G)
    return np.maximum(peak, horizon - G)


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
    R = U.shape[0]
    # Draw-major work: row j of U.T is draw j of every replication, so each
    # cycle's "any attempt succeeded" is a reduction over a few contiguous
    # rows (free transpose when U came from engines.streams.sensing_uniforms).
    hit = np.ascontiguousarray(U.T) < cp.draw_probability[:, None]
    success_t = np.zeros((cp.task.size, R), dtype=bool)
    for i, (a, k) in enumerate(zip(cp.draw_start.tolist(), cp.attempts.tolist(), strict=True)):
        if k:
            np.logical_or.reduce(hit[a:a + k], axis=0, out=success_t[i])
    return _totals(cp, success_t, np.zeros(R))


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
    fail_t = np.ascontiguousarray(V.T) < tilt.tilted[:, None]
    log_w = np.zeros(V.shape[0])
    for i in range(n):
        log_w += np.where(fail_t[i], tilt.log_lr_fail[i], tilt.log_lr_success[i])
    return _totals(cp, ~fail_t, log_w)


def _totals(cp: CompiledPlan, success_t: NDArray[np.bool_], log_weight: NDArray[np.float64]
            ) -> BlockTotals:
    """The AoI and counters of R replications from the (n, R) update outcomes."""
    R = success_t.shape[1]
    attempted = cp.attempted
    success_t[~attempted] = False
    task_aoi = np.empty((R, cp.n_tasks), dtype=np.int64)
    peak = np.empty((R, cp.n_tasks), dtype=np.int64)
    for k, idx in enumerate(cp.task_cycles):
        g, d = cp.generation[idx], cp.delivery[idx]
        s = success_t[idx].T  # (R, n_k) view with contiguous columns
        task_aoi[:, k] = aoi.total_aoi_sample_paths(g, d, s, cp.horizon, cp.initial_age)
        peak[:, k] = _peak(g, d, s, cp.horizon, cp.initial_age)
    in_time = cp.delivery <= cp.horizon
    return BlockTotals(
        total_aoi=task_aoi.sum(axis=1),
        task_aoi=task_aoi,
        peak_aoi=peak,
        attempted=np.full(R, int(attempted.sum()), dtype=np.int64),
        successful=success_t.sum(axis=0, dtype=np.int64),
        delivered=success_t[in_time].sum(axis=0, dtype=np.int64),
        log_weight=log_weight,
    )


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


def simulate_block(plan: Plan | CompiledPlan, sensing_rngs: Iterable[np.random.Generator]
                   ) -> BlockTotals:
    """Totals of a block of replications under the ``mean`` link.

    Parameters
    ----------
    plan : Plan or CompiledPlan
    sensing_rngs : iterable of numpy.random.Generator
        One sensing stream per replication, in block order.

    Returns
    -------
    BlockTotals
    """
    cp = plan if isinstance(plan, CompiledPlan) else compile_plan(plan)
    return simulate_uniforms(cp, draw_uniforms(cp, sensing_rngs))
