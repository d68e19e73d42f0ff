"""The one integer switch over the compiled methods (numba's on-disk cache keeps a kernel that calls
them by name; a kernel that took the step function as an argument would recompile in every process).
"""

from __future__ import annotations

from armik.ik.methods import adaptive_dls, dls, lm, pinv, sdls, svd, transpose, truncated
from armik.ik.rules import inline


@inline
def step(code, J, m, free, e, p0, p1, kappa, A, y, dq):
    """dq = the step of the method with this code (`armik.ik.methods.COMPILED`) on J's free columns."""
    if code == 0:
        transpose.step(J, m, free, e, p0, p1, kappa, A, y, dq)
    elif code == 1:
        pinv.step(J, m, free, e, p0, p1, kappa, A, y, dq)
    elif code == 2:
        svd.step(J, m, free, e, p0, p1, kappa, A, y, dq)
    elif code == 3:
        truncated.step(J, m, free, e, p0, p1, kappa, A, y, dq)
    elif code == 4:
        dls.step(J, m, free, e, p0, p1, kappa, A, y, dq)
    elif code == 5:
        adaptive_dls.step(J, m, free, e, p0, p1, kappa, A, y, dq)
    elif code == 6:
        sdls.step(J, m, free, e, p0, p1, kappa, A, y, dq)
    else:
        lm.step(J, m, free, e, p0, p1, kappa, A, y, dq)
