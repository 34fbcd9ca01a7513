"""Experiments: Monte Carlo runs of one scenario and campaigns of many, with their statistics.

One replication driver (:mod:`~aoi_des.experiments.replications`) serves
``simulate``, campaigns and the benchmark; results are tables with one column
schema (:mod:`~aoi_des.experiments.results`) written with their metadata
(:mod:`~aoi_des.experiments.output`); campaigns live in a SQLite store.
"""
