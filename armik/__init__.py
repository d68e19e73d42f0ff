"""armik: human reaching in MuJoCo with readable Jacobian inverse kinematics.

    >>> import armik
    >>> arm = armik.Arm.load("planar")                      # 1.75 m, 75 kg adult, 3 joints
    >>> r = armik.solve(arm, (0.5, 0.5), q0=np.radians([10, 20, 30]), method="dls")
    >>> r.status, r.error, np.degrees(r.q)

Angles are radians in the API (degrees where people read them: the command line, recordings).
"""

from armik.arm import Arm
from armik.errors import ArmikError
from armik.inverses import METHOD_INFO
from armik.solve import DEFAULT_MAX_ITER, METHODS, History, IKResult, Status, solve, velocity_ik

__all__ = [
    "Arm", "ArmikError", "METHOD_INFO", "METHODS", "DEFAULT_MAX_ITER", "History", "IKResult", "Status",
    "solve", "velocity_ik",
]
__version__ = "0.1.0"
