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

from typing import Literal, cast, overload

import numpy as np

from aoi_des.errors import ArgumentError, choice_error
from aoi_des.model import aoi
from aoi_des.planning.schedule import Plan

METHODS = ("exact", "approx")
"""Methods of :func:`expected_total_aoi`."""


def _updates(plan: Plan) -> dict[str, np.ndarray]:
    """Per-cycle task, generation, delivery and probability (empty arrays for no cycle)."""
    if not plan.cycles:
        return {"task": np.zeros(0, dtype=np.int64), "generation_slot": np.zeros(0, dtype=np.int64),
                "delivery_slot": np.zeros(0, dtype=np.int64), "success_probability": np.zeros(0)}
    return plan.arrays()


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


__all__ = ["METHODS", "expected_aoi_path", "expected_total_aoi"]
