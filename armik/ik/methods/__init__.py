"""The Jacobian inverses: each maps a task-space error Δe (m) to a joint step Δθ (rad).

One file per method, each holding its formula as a short numpy function (`inverse(J, e, **options)`,
the definition the reference loop runs), its compiled step (`step`, the same formula in numba with
closed forms for small JJᵀ), its options with their defaults and its step cap. J is the task
Jacobian (rows = task dimensions, columns = joints, m/rad), with SVD J = U S Vᵀ.

Sources: Buss (2004), Introduction to inverse kinematics with Jacobian transpose, pseudoinverse and
damped least squares methods; Wampler (1986), IEEE Trans. SMC 16:93; Nakamura & Hanafusa (1986),
J. Dyn. Syst. Meas. Control 108:163; Chiaverini (1997), IEEE Trans. Robot. Autom. 13:398; Buss & Kim
(2005), J. Graphics Tools 10(3):37-49; Chan & Lawrence (1988), Proc. IEEE ICRA 752; Sugihara
(2011), IEEE Trans. Robot. 27:984 (error-scaled damping); Laczkó & Tibold, lecture "Solving inverse kinematics for
neuromorphic movement control" (two misprints corrected: see `dls` and `pinv`).

Adding a method: write `inverse(J, e, **options)` and call `register(name, inverse, options=...)`;
it runs in the reference loop at once (`solve(..., method=name)`). To compile it, give it a numba
`step` with the signature of the others and a branch in `armik.ik.methods.dispatch`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from armik.errors import ArmikError
from armik.ik.methods import adaptive_dls, dls, lm, pinv, sdls, svd, transpose, truncated

Inverse = Callable[..., np.ndarray]


@dataclass(frozen=True)
class MethodInfo:
    """A method: its inverse, options with defaults, per-step joint cap (deg), the option the reversal
    guard may raise, and its compiled form (`code` in `dispatch.step`, None for reference-loop only)."""

    inverse: Inverse
    options: dict[str, Any] = field(default_factory=dict)
    step_cap_deg: float = 45.0
    damping_option: str | None = None
    code: int | None = None
    kernel_params: Callable[[dict[str, Any]], tuple[float, float, float]] | None = None


COMPILED: tuple[ModuleType, ...] = (transpose, pinv, svd, truncated, dls, adaptive_dls, sdls, lm)
"""The compiled methods, in the order of their codes in `dispatch.step`."""

METHOD_INFO: dict[str, MethodInfo] = {
    mod.__name__.rsplit(".", 1)[1]: MethodInfo(mod.inverse, dict(mod.OPTIONS), mod.STEP_CAP_DEG, mod.DAMPING_OPTION,
                                              code, mod.kernel_params)
    for code, mod in enumerate(COMPILED)
}
"""Every armik method by name."""


def register(name: str, inverse: Inverse, options: dict[str, Any] | None = None, step_cap_deg: float = 45.0,
             damping_option: str | None = None) -> MethodInfo:
    """Add a method that runs in the reference loop (`armik.solve(..., method=name)`).

    Args:
        name: the method's name (not one already taken).
        inverse: Δθ = inverse(J, e, **options): J (m, n) m/rad, e (m,) m, Δθ (n,) rad.
        options: its options with their defaults (non-negative numbers).
        step_cap_deg: the largest joint step per iteration, degrees.
        damping_option: the option (a damping, m) the reversal guard may raise.
    Returns:
        The method's MethodInfo.
    """
    if name in METHOD_INFO or name == "mink":
        raise ArmikError(f"method {name!r} exists already")
    info = MethodInfo(inverse, dict(options or {}), float(step_cap_deg), damping_option)
    METHOD_INFO[name] = info
    return info


def unregister(name: str) -> None:
    """Remove a method added with `register`."""
    info = METHOD_INFO.get(name)
    if info is None or info.code is not None:
        raise ArmikError(f"{name!r} is not a registered user method")
    del METHOD_INFO[name]
