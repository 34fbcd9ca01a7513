"""The sensing model of a scenario (Section II-B, eqs. (2)-(4)): its ``xi`` and ``p_th``.

Thin wrappers of :mod:`aoi_des.model.sensing` that take the parameters from a
:class:`~aoi_des.config.scenario.Scenario`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aoi_des.model.sensing import attempts_needed, update_success_probability

if TYPE_CHECKING:
    from aoi_des.config.scenario import Scenario

__all__ = ["sensing_attempts_needed", "sensing_success_probability"]


def sensing_attempts_needed(scenario: Scenario, distance_m: ArrayLike) -> NDArray[np.int64]:
    """Smallest number of attempts with ``P >= p_th`` at UAV-target distances [m] (eqs. (3)-(4))."""
    return attempts_needed(distance_m, scenario.sensing.xi_per_m, scenario.sensing.p_th)


def sensing_success_probability(scenario: Scenario, distance_m: ArrayLike, attempts: ArrayLike
                                ) -> NDArray[np.float64]:
    """``P = 1 - (1 - exp(-xi d))**omega`` of an update (eq. (3)); distance in [m]."""
    return update_success_probability(distance_m, scenario.sensing.xi_per_m, attempts)
