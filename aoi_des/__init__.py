"""aoi-des: discrete-event Monte Carlo simulation of the Age of Information in a
cellular Internet of UAVs.

Implements the system of S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor,
"Sensing and Communication Tradeoff Design for AoI Minimization in a Cellular
Internet of UAVs": one UAV senses N ground tasks (each attempt succeeds with
probability exp(-xi d)) and uploads the data to a BS over an air-to-ground
channel with an SNR threshold; the paper's optimizer plans the cycles, and a
SimPy model executes the plan over many sampled realizations.

Public API
----------
load_scenario, Scenario
link_budget, sensing_attempts_needed, sensing_success_probability
plan, Plan, Cycle, expected_total_aoi
simulate, SimulationResult (Monte Carlo runner over the SimPy / vectorized engines)
load_campaign, run_campaign, campaign_status, campaign_summary, export (campaigns)
optimize_cycle, optimal_flight_time, average_gain (one update cycle, Section IV)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.config.link import LinkBudget, link_budget
from aoi_des.config.scenario import Scenario, load_scenario
from aoi_des.config.schema import bundled_names
from aoi_des.errors import AoiDesError, InfeasibleError, ScenarioError
from aoi_des.experiments.montecarlo import SimulationResult, simulate
from aoi_des.model.sensing import attempts_needed, update_success_probability
from aoi_des.planning.cycle import average_gain, optimal_flight_time, optimize_cycle
from aoi_des.planning.expected import expected_aoi_path, expected_total_aoi
from aoi_des.planning.policies import POLICIES, plan
from aoi_des.planning.schedule import Cycle, Plan

if TYPE_CHECKING:
    pass

__version__ = "0.1.0"

# The campaign layer (SQLite store, joblib/Dask runner) is imported on first
# use: most users of the physics and planner never need it.
_LAZY = {
    "load_campaign": "experiments.campaign",
    "run_campaign": "experiments.runner",
    "campaign_status": "experiments.reports",
    "campaign_summary": "experiments.reports",
    "campaign_paired": "experiments.reports",
    "export": "experiments.reports",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'aoi_des' has no attribute {name!r}")


def sensing_attempts_needed(scenario: Scenario, distance_m: ArrayLike) -> NDArray[np.int64]:
    """Smallest number of attempts with ``P >= p_th`` at UAV-target distances [m] (eqs. (3)-(4))."""
    return attempts_needed(distance_m, scenario.sensing.xi_per_m, scenario.sensing.p_th)


def sensing_success_probability(
    scenario: Scenario, distance_m: ArrayLike, attempts: ArrayLike
) -> NDArray[np.float64]:
    """``P = 1 - (1 - exp(-xi d))**omega`` of an update (eq. (3)); distance in [m]."""
    return update_success_probability(distance_m, scenario.sensing.xi_per_m, attempts)


__all__ = [
    "POLICIES",
    "AoiDesError",
    "Cycle",
    "InfeasibleError",
    "LinkBudget",
    "Plan",
    "Scenario",
    "ScenarioError",
    "SimulationResult",
    "__version__",
    "average_gain",
    "bundled_names",
    "campaign_paired",
    "campaign_status",
    "campaign_summary",
    "expected_aoi_path",
    "expected_total_aoi",
    "export",
    "link_budget",
    "load_campaign",
    "load_scenario",
    "optimal_flight_time",
    "optimize_cycle",
    "plan",
    "run_campaign",
    "sensing_attempts_needed",
    "sensing_success_probability",
    "simulate",
]
