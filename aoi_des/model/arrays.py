"""Type aliases of the numpy arrays the package passes around, one dtype each.

For annotations: a ``FloatArray`` holds a quantity in the unit its name or
docstring states; an ``IntArray`` holds slots, counts or indices.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
"""Array of float64."""

IntArray = NDArray[np.int64]
"""Array of int64."""

__all__ = ["FloatArray", "IntArray"]
