"""Pure physics and AoI math (the bottom layer): functions on floats and numpy arrays.

Geometry and kinematics (eq. (1)), probabilistic sensing (eqs. (2)-(4)), the
air-to-ground channel models (Al-Hourani; 3GPP TR 36.777), the radio chain
(eqs. (5)-(9)) and the Age of Information (eq. (10) and Section III). Nothing
here knows a scenario, a plan or a file.
"""
