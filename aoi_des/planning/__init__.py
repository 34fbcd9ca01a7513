"""Planning (Sections IV and V of the paper): one-cycle optimizers, the DP, the policies.

A :class:`~aoi_des.planning.schedule.Plan` is what the engines execute.
Imports only :mod:`aoi_des.config` and :mod:`aoi_des.model`.
"""
