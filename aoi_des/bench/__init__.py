"""Benchmark suite: every figure is a ratio of two things timed side by side.

A benchmark number in seconds says more about the machine and its load
than about the code. Each measurement here therefore times two things on the
same machine in the same run, interleaved ``a, b, a, b, ...`` (at least five
repeats of each), and reports their ratio: the median of the per-repeat
ratios, with the smallest and largest, next to the medians, minima and
maxima of ``a`` and ``b``. Slow drifts of the machine's speed hit both sides
of a pair alike and cancel in the ratio. What does not cancel is another
program taking a core during one side of a pair (the two-worker run above
all), so every timed sample also records the load other processes put on the
machine meanwhile (``other_load_cores``, from psutil when installed); a
record then gives ``disturbed_repeats`` and ``ratio_quiet``, the median
ratio over the undisturbed repeats (:mod:`aoi_des.bench.timing`).

The sixteen measurements (names as in the output), each described in its module:

* :mod:`aoi_des.bench.simpy_engine`: ``simpy_overhead`` (the SimPy engine /
  bare SimPy, per event) and ``event_vs_slot`` (a slot-ticking model / the
  engine, with identical results);
* :mod:`aoi_des.bench.vectorized`: ``vectorized_vs_simpy`` (replications per
  second) and ``vectorized_vs_rng_floor`` (the engine / drawing its uniforms);
* :mod:`aoi_des.bench.importance`: ``importance_sampling`` (importance / naive
  sampling, per replication, with the variance-reduction factor at
  ``p_th = 0.9999``);
* :mod:`aoi_des.bench.randomized`: ``randomized_policy`` (the random
  baseline as a distribution: its pool of orders per replication / planning
  one order, with the cost over one order drawn once and both intervals);
* :mod:`aoi_des.bench.closed_loop`: ``closed_loop`` (each closed-loop policy
  per replication / the open-loop dp plan, both SimPy);
* :mod:`aoi_des.bench.parallel`: ``parallel_speedup`` (1 worker / 2 loky
  workers, against 0.95 of the ceiling) and ``parallel_ceiling`` (the same
  work in one process / in two independent processes, half each, without
  joblib), timed together;
* :mod:`aoi_des.bench.memory`: ``memory_per_replication`` (marginal peak RSS over the
  result table's own bytes);
* :mod:`aoi_des.bench.planner`: ``planner`` (planning time / target) and
  ``scalar_transmission`` (the transmission flight, vectorised / scalar);
* :mod:`aoi_des.bench.fleet`: a fleet of 10 UAVs, 50 tasks, 3 subchannels:
  ``fleet_planning`` and ``fleet_vectorized`` (planning it, and 10^4
  replications of its plan on the vectorized engine, each / 5 s) and
  ``fleet_simpy_overhead`` (its SimPy model / bare SimPy, per event);
* :mod:`aoi_des.bench.end_to_end`: ``end_to_end`` (the Fig. 1 and Fig. 6
  campaigns / 5 minutes).

``quick=True`` runs every measurement at a small size (under a minute in
all; the planner and the campaigns then run on reduced horizons and grids,
as the output says): it checks that the suite works, its ratios are not the
figures to quote.

This package sits at the top of the package, next to the CLI: it imports the
public engines and writes only temporary files (a pickled plan for the child
processes of :mod:`aoi_des.bench.children`, the campaign stores), removed
when it ends. The runner is :func:`aoi_des.bench.suite.run_benchmarks`; this
``__init__`` imports nothing, so that a child process started with
``python -m aoi_des.bench.busy`` loads only what it runs.
"""
