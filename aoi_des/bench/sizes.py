"""How big each measurement of the benchmark suite is: the full and the quick sizes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["FULL", "QUICK", "SEED", "Sizes"]

#: Root seed of every benchmark's replication streams.
SEED = 0


@dataclass(frozen=True)
class Sizes:
    """How big each measurement is (one set for the full run, one for ``quick``).

    Attributes
    ----------
    repeats : int
        Interleaved repeats of each side (>= 5).
    engine_replications : int
        SimPy replications per sample of ``simpy_overhead`` / ``event_vs_slot``.
    reference_replications : int
        Slot-ticking replications per sample of ``event_vs_slot``.
    check_replications : int
        Replications on which the slot reference and the engine are compared.
    vectorized_replications, des_replications : int
        Per sample of ``vectorized_vs_simpy`` and ``vectorized_vs_rng_floor``
        (the vectorized count also per sample of ``importance_sampling``).
    per_generator_replications : int
        Per sample of the per-replication-Generator floor.
    parallel_work_s : float
        Work of one ``parallel_speedup`` run on one worker [s] (also the
        work the ``parallel_ceiling`` processes share).
    busy_loop_s : float
        Duration of one raw-scaling busy loop alone [s].
    memory_vectorized, memory_des : tuple of int
        (small, large) replication counts of ``memory_per_replication``. The
        small SimPy count is past the replications whose sensing blocks the
        process keeps (``4 x 1024``: 1.5 MiB of uniforms on the paper plan),
        so that the bounded cache is in the fixed baseline, not in the
        growth per replication.
    closed_loop_replications : int
        SimPy replications per sample of ``closed_loop`` (each policy and the dp plan).
    importance_naive_replications, importance_replications : int
        Naive (at least; raised until it holds failures) and importance
        replications whose variances ``importance_sampling`` compares.
    paper_horizon, paper_tasks : int or None
        Horizon and number of tasks (the first ones) of the paper scenario in
        ``planner`` (None: the scenario's).
    large_tasks, large_horizon : int
        The large planning case.
    transmission_scalar_runs, transmission_vector_runs : int
        Transmission flights per sample of ``scalar_transmission`` (scalar
        and vectorised twin).
    fleet_uavs, fleet_tasks, fleet_horizon, fleet_subchannels : int
        The fleet of the ``fleet_*`` rows: K UAVs, N tasks, T [slots], M.
    fleet_replications, fleet_engine_replications : int
        Replications per sample of ``fleet_vectorized`` and of
        ``fleet_simpy_overhead``.
    campaign_overrides : dict or None
        ``load_campaign`` overrides per campaign (None: the bundled files as they are).
    """

    repeats: int
    engine_replications: int
    reference_replications: int
    check_replications: int
    vectorized_replications: int
    des_replications: int
    per_generator_replications: int
    parallel_work_s: float
    busy_loop_s: float
    memory_vectorized: tuple[int, int]
    memory_des: tuple[int, int]
    importance_naive_replications: int
    importance_replications: int
    randomized_replications: int
    closed_loop_replications: int
    paper_horizon: int | None
    paper_tasks: int | None
    large_tasks: int
    large_horizon: int
    transmission_scalar_runs: int
    transmission_vector_runs: int
    fleet_uavs: int
    fleet_tasks: int
    fleet_horizon: int
    fleet_subchannels: int
    fleet_replications: int
    fleet_engine_replications: int
    campaign_overrides: dict[str, dict[str, Any]] | None


FULL = Sizes(
    repeats=5, engine_replications=500, reference_replications=3, check_replications=5,
    vectorized_replications=100_000, des_replications=500, per_generator_replications=2000,
    parallel_work_s=20.0, busy_loop_s=1.0,
    memory_vectorized=(10_000, 1_000_000), memory_des=(10_000, 100_000),
    importance_naive_replications=100_000, importance_replications=10_000,
    randomized_replications=2000, closed_loop_replications=300, paper_horizon=None,
    paper_tasks=None, large_tasks=20, large_horizon=100_000, transmission_scalar_runs=100,
    transmission_vector_runs=6, fleet_uavs=10, fleet_tasks=50, fleet_horizon=30_000,
    fleet_subchannels=3, fleet_replications=10_000, fleet_engine_replications=100,
    campaign_overrides=None,
)

_QUICK_REPS = {"replications.precision": 0.02, "replications.min": 200,
               "replications.max": 2000, "replications.batch": 100}
QUICK = Sizes(
    repeats=5, engine_replications=20, reference_replications=1, check_replications=2,
    vectorized_replications=10_000, des_replications=50, per_generator_replications=300,
    parallel_work_s=0.3, busy_loop_s=0.1, memory_vectorized=(1_000, 100_000),
    memory_des=(100, 1_000), importance_naive_replications=20_000, importance_replications=2_000,
    randomized_replications=200, closed_loop_replications=20,
    paper_horizon=3000, paper_tasks=2, large_tasks=3,
    large_horizon=3000, transmission_scalar_runs=40, transmission_vector_runs=3,
    fleet_uavs=4, fleet_tasks=10, fleet_horizon=6000, fleet_subchannels=2,
    fleet_replications=1000, fleet_engine_replications=10,
    campaign_overrides={
        "fig1_total_time": {"grid.timing.horizon_slots": [10_000], **_QUICK_REPS},
        "fig6_thresholds": {"grid.radio.snr_threshold_db": [20.0], "grid.sensing.p_th": [0.99],
                            **_QUICK_REPS},
    },
)
