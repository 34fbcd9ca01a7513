"""Records of a SimPy replication: its totals and, on request, its trace.

The engine (:mod:`aoi_des.engines.des`) returns a :class:`ReplicationResult`;
with ``trace=True`` it carries a :class:`Trace` of :class:`TraceEvent` rows
and the per-slot ages, from which the plots of a sample path are made.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["ReplicationResult", "Trace", "TraceEvent"]


class TraceEvent(NamedTuple):
    """One event of a traced replication.

    Attributes
    ----------
    slot : int
        Instant of the event [slot].
    kind : str
        ``"start"`` (cycle starts), ``"sense"`` (first attempt starts),
        ``"attempt"`` (an attempt ends; value: its success), ``"generate"``
        (sensing ends; value: the update's success), ``"block"`` (a channel
        block is drawn; value: ``(los, shadowing_db)``), ``"deliver"`` (the
        upload is complete; value: the update's success) or ``"lost"`` (the
        upload was not complete at ``T``; value: the update's success).
    task : int
        0-based task index.
    cycle : int
        0-based index of the cycle in the plan.
    value : Any
        See ``kind``; None for ``"start"`` and ``"sense"``.
    """

    slot: int
    kind: str
    task: int
    cycle: int
    value: Any = None


@dataclass(frozen=True)
class Trace:
    """Events and AoI sample paths of one replication.

    Attributes
    ----------
    events : tuple of TraceEvent
        In processing order (time order; same-instant events in the order
        SimPy processed them).
    aoi : ndarray of int64, shape (N, T)
        ``aoi[n, t - 1] = A_n(t)`` [slots], as seen by the sampler after the
        model events of instant ``t``.
    """

    events: tuple[TraceEvent, ...]
    aoi: NDArray[np.int64]


@dataclass(frozen=True)
class ReplicationResult:
    """Per-replication totals (a few numbers) and the optional trace.

    Attributes
    ----------
    total_aoi : int
        ``sum_n sum_{t=1}^T A_n(t)`` [slots].
    task_aoi : ndarray of int64, shape (N,)
        ``sum_{t=1}^T A_n(t)`` of each task [slots].
    peak_aoi : ndarray of int64, shape (N,)
        ``max_{1<=t<=T} A_n(t)`` of each task [slots].
    attempted, successful, delivered : int
        Updates whose sensing completed by T / that also succeeded / that
        were also delivered by T.
    trace : Trace or None
        Only with ``trace=True``.
    log_weight : float
        Log likelihood ratio under importance sampling (0 for naive sampling).
    """

    total_aoi: int
    task_aoi: NDArray[np.int64]
    peak_aoi: NDArray[np.int64]
    attempted: int
    successful: int
    delivered: int
    trace: Trace | None = None
    log_weight: float = 0.0
