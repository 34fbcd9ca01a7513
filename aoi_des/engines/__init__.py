"""Engines: one replication (SimPy) or a block of them (numpy), and their random streams.

Engines return records (totals per replication, optional traces); they do
not summarize. Imports only the layers below (planning, config, model).
"""
