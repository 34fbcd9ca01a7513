"""Scenarios: frozen, validated parameters, their file format, and the link on a scenario.

Imports only :mod:`aoi_des.model` (and :mod:`aoi_des.errors`).
"""
