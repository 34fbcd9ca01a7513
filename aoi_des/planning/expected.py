"""Expected Age of Information of a plan (Section II-D of the paper).

The planner's figures of merit: the expected total AoI of a materialized
plan, exactly (the recursion of eq. (10) in expectation) or under the
paper's ``P ~ 1`` approximation (eqs. (12)-(13)), and the expected age at
every slot for plots. The AoI mathematics is :mod:`aoi_des.model.aoi`; this
module feeds it the cycles of a :class:`~aoi_des.planning.schedule.Plan`.

References
----------
.. [1] S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor, "Sensing and
   Communication Tradeoff Design for AoI Minimization in a Cellular Internet
   of UAVs", eqs. (10)-(13).
"""

from __future__ import annotations

import math
from typing import Any, Literal, cast, overload

import numpy as np
from numpy.typing import NDArray

from aoi_des.errors import ArgumentError, choice_error
from aoi_des.model import aoi
from aoi_des.planning.schedule import Plan

METHODS = ("exact", "approx")
"""Methods of :func:`expected_total_aoi`."""


def _updates(plan: Plan) -> dict[str, np.ndarray]:
    """Per-cycle task, generation, delivery and probability (empty arrays for no cycle)."""
    # The four columns of Plan.arrays() this module reads, without the others: the
    # orders of a randomized policy take both expectations of every order planned.
    cycles = plan.cycles
    return {"task": np.asarray([c.task for c in cycles], dtype=np.int64),
            "generation_slot": np.asarray([c.generation_slot for c in cycles], dtype=np.int64),
            "delivery_slot": np.asarray([c.delivery_slot for c in cycles], dtype=np.int64),
            "success_probability": np.asarray([c.success_probability for c in cycles],
                                              dtype=float)}


@overload
def expected_total_aoi(plan: Plan, method: str = ..., per_task: Literal[False] = ...
                       ) -> float: ...


@overload
def expected_total_aoi(plan: Plan, method: str = ..., *, per_task: Literal[True]
                       ) -> np.ndarray: ...


@overload
def expected_total_aoi(plan: Plan, method: str = ..., per_task: bool = ...
                       ) -> float | np.ndarray: ...


def expected_total_aoi(plan: Plan, method: str = "exact", per_task: bool = False
                       ) -> float | np.ndarray:
    """Expected total AoI of a plan, ``sum_n sum_{t=1}^T E[A_n(t)]`` [slots].

    Parameters
    ----------
    plan : Plan
    method : {"exact", "approx"}
        The exact recursion of Section II-D, or the paper's P~1
        approximation (see :mod:`aoi_des.model.aoi`).
    per_task : bool
        Return the (N,) per-task totals instead of their sum.

    Returns
    -------
    float or ndarray
        Expected total AoI [slots] (eq. (11)'s objective in expectation).

    Raises
    ------
    ArgumentError
        Field ``method`` for an unknown method.
    """
    if method not in METHODS:
        raise choice_error(ArgumentError, "method", method, METHODS, "method")
    sc = plan.scenario
    a = _updates(plan)
    per = aoi.per_task_expected_total_aoi(
        a["task"], a["generation_slot"], a["delivery_slot"], a["success_probability"],
        sc.n_tasks, sc.horizon_slots, initial_age=sc.timing.initial_age_slots,
        method=cast(Literal["exact", "approx"], method))
    return np.asarray(per, dtype=float) if per_task else float(np.sum(per))


def expected_aoi_path(plan: Plan) -> np.ndarray:
    """Expected age ``E[A_n(t)]`` of every task at t = 1..T, shape (N, T) [slots] (for plots)."""
    sc = plan.scenario
    a = _updates(plan)
    out = np.empty((sc.n_tasks, sc.horizon_slots))
    for n in range(sc.n_tasks):
        sel = a["task"] == n
        out[n] = aoi.aoi_path_expected(a["generation_slot"][sel], a["delivery_slot"][sel],
                                       a["success_probability"][sel], sc.horizon_slots,
                                       initial_age=sc.timing.initial_age_slots)
    return out


class Expectation:
    """The analytical expectations of a plan, or of a randomized policy, under the mean link.

    Attributes
    ----------
    exact, approx : float
        Expected total AoI, exact and under the paper's P~1 approximation
        [slots]; for a randomized policy the mean over the orders simulated.
    exact_task, approx_task : ndarray, shape (N,)
        The same per task.
    orders : int or None
        Orders averaged (None: one plan, the values are exact).
    exact_se, approx_se : float
        Standard errors of the means over orders (NaN for one plan).
    by_order : dict of str to ndarray, optional
        Per order ``k``: ``exact`` and ``approx`` (K,), ``exact_task`` and
        ``approx_task`` (K, N).
    """

    def __init__(self, exact: float, approx: float, exact_task: Any, approx_task: Any,
                 orders: int | None = None, exact_se: float = math.nan,
                 approx_se: float = math.nan,
                 by_order: dict[str, NDArray[np.float64]] | None = None) -> None:
        self.exact = float(exact)
        self.approx = float(approx)
        self.exact_task = np.asarray(exact_task, dtype=float)
        self.approx_task = np.asarray(approx_task, dtype=float)
        self.orders = orders
        self.exact_se = float(exact_se)
        self.approx_se = float(approx_se)
        self.by_order = by_order

    def value(self, which: str, task: int | None = None) -> float:
        """``exact`` or ``approx``, of the total (``task`` None) or of one task [slots]."""
        return float(getattr(self, which)) if task is None \
            else float(getattr(self, f"{which}_task")[task])


def expectation(plan: Plan) -> Expectation:
    """:class:`Expectation` of a plan (:func:`expected_total_aoi`, eqs. (10)-(11)).

    Both methods from one reading of the plan's cycles (the values of
    :func:`expected_total_aoi` with ``per_task=True``).
    """
    sc = plan.scenario
    a = _updates(plan)
    exact, approx = (np.asarray(x, dtype=float) for x in aoi.per_task_expected_total_aois(
        a["task"], a["generation_slot"], a["delivery_slot"], a["success_probability"],
        sc.n_tasks, sc.horizon_slots, initial_age=sc.timing.initial_age_slots,
        methods=("exact", "approx")))
    # The totals as expected_total_aoi gives them: the sums of the per-task values.
    return Expectation(float(np.sum(exact)), float(np.sum(approx)), exact, approx)


def plan_summary(plan: Plan) -> dict[str, Any]:
    """A plan's figures as plain values (a campaign store's ``plans`` table, metadata).

    ``n_cycles``, ``sequence`` (the task of each cycle), ``dropped_cycles``,
    ``reason``, ``planning_time_s``, ``time_split`` and
    ``sensing_to_transmission_ratio`` (:meth:`~aoi_des.planning.schedule.Plan.time_split`),
    ``expected_task_aoi_exact`` [slots], ``seed``, and ``expected_exact``,
    ``expected_approx`` (the expected total AoI [slots]); a fleet's plan adds
    ``expected_dedicated``, the exact expectation of its UAVs' plans under
    the paper's dedicated-subchannel assumption (``Plan.dedicated``).
    """
    split = plan.time_split()
    exact = expected_total_aoi(plan, "exact", per_task=True)
    sens = split["flight_slots"] + split["attempt_slots"]
    tx = split["transmission_slots"]
    return {
        "n_cycles": len(plan),
        "sequence": [int(c.task) for c in plan.cycles],
        "dropped_cycles": plan.dropped_cycles,
        "reason": plan.reason,
        "planning_time_s": plan.planning_time_s,
        "time_split": split,
        "sensing_to_transmission_ratio": sens / tx if tx else None,
        "expected_task_aoi_exact": exact.tolist(),
        "seed": plan.seed,
        "expected_exact": float(np.sum(exact)),
        "expected_approx": float(expected_total_aoi(plan, "approx")),
        **({"uavs": plan.scenario.n_uavs,
            "expected_dedicated": float(expected_total_aoi(plan.dedicated or plan, "exact"))}
           if plan.uavs else {}),
    }


__all__ = ["METHODS", "Expectation", "expectation", "expected_aoi_path", "expected_total_aoi",
           "plan_summary"]
