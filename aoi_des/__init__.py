"""aoi-des: discrete-event Monte Carlo simulation of the Age of Information in a
cellular Internet of UAVs.

Implements the system of S. Zhang, H. Zhang, L. Song, Z. Han and H. V. Poor,
"Sensing and Communication Tradeoff Design for AoI Minimization in a Cellular
Internet of UAVs": one UAV senses N ground tasks (each attempt succeeds with
probability exp(-xi d)) and uploads the data to a BS over an air-to-ground
channel with an SNR threshold; the paper's optimizer plans the cycles, and a
SimPy model executes the plan over many sampled realizations.

Public API (the layer each name comes from in brackets)
-------------------------------------------------------
Scenarios [config]: load_scenario, Scenario, bundled_names, link_budget,
LinkBudget, sensing_attempts_needed, sensing_success_probability.
Planning [planning]: plan, Plan, Cycle, POLICIES, expected_total_aoi,
expected_aoi_path, optimize_cycle, optimal_flight_time, average_gain.
Monte Carlo [experiments]: simulate, SimulationResult, estimate,
paired_difference; campaigns: load_campaign, run_campaign, campaign_status,
campaign_summary, campaign_paired, campaign_metadata, export; result files:
run_metadata, write_table, read_metadata.
Errors: AoiDesError, FieldError, ScenarioError, SimulationError,
CampaignError, InfeasibleError.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from aoi_des._version import __version__
from aoi_des.errors import (
    AoiDesError,
    CampaignError,
    FieldError,
    InfeasibleError,
    ScenarioError,
    SimulationError,
)

if TYPE_CHECKING:  # what the lazy table below provides, for type checkers
    from aoi_des.config.link import LinkBudget, link_budget
    from aoi_des.config.scenario import Scenario, load_scenario
    from aoi_des.config.schema import bundled_names
    from aoi_des.config.sensing import sensing_attempts_needed, sensing_success_probability
    from aoi_des.experiments.campaign import load_campaign
    from aoi_des.experiments.montecarlo import SimulationResult, simulate
    from aoi_des.experiments.output import read_metadata, run_metadata, write_table
    from aoi_des.experiments.reports import (
        campaign_metadata,
        campaign_paired,
        campaign_status,
        campaign_summary,
        export,
    )
    from aoi_des.experiments.runner import run_campaign
    from aoi_des.experiments.stats import estimate, paired_difference
    from aoi_des.planning.cycle import average_gain, optimal_flight_time, optimize_cycle
    from aoi_des.planning.expected import expected_aoi_path, expected_total_aoi
    from aoi_des.planning.policies import POLICIES, plan
    from aoi_des.planning.schedule import Cycle, Plan

# Public names are loaded from their modules on first use (PEP 562). Importing
# every layer costs about 0.85 s here (numpy, scipy, pandas, simpy, joblib);
# with this table `aoi-des --help` takes 0.04 s instead of 0.89 s (median of
# 15 runs on the project's 2-core machine), and a script pays only for what
# it uses.
_LAZY = {
    "Scenario": "config.scenario", "load_scenario": "config.scenario",
    "bundled_names": "config.schema",
    "LinkBudget": "config.link", "link_budget": "config.link",
    "sensing_attempts_needed": "config.sensing", "sensing_success_probability": "config.sensing",
    "Cycle": "planning.schedule", "Plan": "planning.schedule",
    "POLICIES": "planning.policies", "plan": "planning.policies",
    "expected_total_aoi": "planning.expected", "expected_aoi_path": "planning.expected",
    "optimize_cycle": "planning.cycle", "optimal_flight_time": "planning.cycle",
    "average_gain": "planning.cycle",
    "simulate": "experiments.montecarlo", "SimulationResult": "experiments.montecarlo",
    "estimate": "experiments.stats", "paired_difference": "experiments.stats",
    "load_campaign": "experiments.campaign", "run_campaign": "experiments.runner",
    "campaign_status": "experiments.reports", "campaign_summary": "experiments.reports",
    "campaign_paired": "experiments.reports", "campaign_metadata": "experiments.reports",
    "export": "experiments.reports",
    "run_metadata": "experiments.output", "write_table": "experiments.output",
    "read_metadata": "experiments.output",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'aoi_des' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"aoi_des.{module}"), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "POLICIES",
    "AoiDesError",
    "CampaignError",
    "Cycle",
    "FieldError",
    "InfeasibleError",
    "LinkBudget",
    "Plan",
    "Scenario",
    "ScenarioError",
    "SimulationError",
    "SimulationResult",
    "__version__",
    "average_gain",
    "bundled_names",
    "campaign_metadata",
    "campaign_paired",
    "campaign_status",
    "campaign_summary",
    "estimate",
    "expected_aoi_path",
    "expected_total_aoi",
    "export",
    "link_budget",
    "load_campaign",
    "load_scenario",
    "optimal_flight_time",
    "optimize_cycle",
    "paired_difference",
    "plan",
    "read_metadata",
    "run_campaign",
    "run_metadata",
    "sensing_attempts_needed",
    "sensing_success_probability",
    "simulate",
    "write_table",
]
