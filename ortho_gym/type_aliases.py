"""Type aliases shared across ortho-gym.

All arrays are ``float64`` numpy arrays unless a name says otherwise; lengths are in metres,
angles in radians, forces in newtons, torques in newton-metres, time in seconds.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: A float64 array of any shape.
Array = NDArray[np.float64]
#: A point or direction in the world frame, shape (3,).
Vec3 = NDArray[np.float64]
#: A 3×3 matrix, shape (3, 3).
Mat3 = NDArray[np.float64]
#: A joint-space vector, shape (n,).
JointVector = NDArray[np.float64]
#: An n×n joint-space matrix.
JointMatrix = NDArray[np.float64]
