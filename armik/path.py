"""Hand paths for a reach: minimum-jerk straight lines, via points, and user-given paths.

A `HandPath` is the hand's planned position, velocity and acceleration sampled at the control
steps t = 0, dt, 2 dt, ..., duration (s; m, m/s, m/s²). `plan_path` makes the human-like one:
Flash, T. & Hogan, N. (1985), The coordination of arm movements: an experimentally confirmed
mathematical model, J. Neurosci. 5(7):1688-1703. Point to point, the hand path that minimises
the integrated squared jerk ∫|d³x/dt³|² dt with the hand at rest at both ends is the straight
line with

    x(τ) = x0 + D (10τ³ − 15τ⁴ + 6τ⁵),   τ = t / T,  D = x_f − x0,

a symmetric bell-shaped speed profile whose peak is 1.875 × the mean speed |D| / T (at τ = 0.5).
With via points the minimum-jerk path is a piecewise quintic (their Appendix): fifth-order
polynomials between the via points, continuous up to the fourth derivative at them, passing
through each via point at its time. It does not stop at the via points.

Nothing here knows about an arm: paths are arrays, and `as_path` turns a user's samples or a
function of time into a `HandPath` on the control grid.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from armik.errors import ArmikError, positive

PEAK_OVER_MEAN_SPEED = 1.875
"""Peak / mean speed of a minimum-jerk reach: ds/dτ at τ = 0.5 is 30/16."""


@dataclass(frozen=True, eq=False)
class HandPath:
    """A planned hand path sampled at the control steps.

    time (N,) s from 0 to the duration; position (N, d) m; velocity (N, d) m/s; acceleration
    (N, d) m/s²; d = 3 (or 2 for a path given in a plane); kind: "min_jerk", "via", "samples"
    or "function"; via (k, d) m: the via points, if any.
    """

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    kind: str = "min_jerk"
    via: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """Movement time (s)."""
        return float(self.time[-1])

    @property
    def dt(self) -> float:
        """Sampling step (s)."""
        return float(self.time[1] - self.time[0])

    @property
    def start(self) -> np.ndarray:
        """The first position (d,) m."""
        return self.position[0]

    @property
    def end(self) -> np.ndarray:
        """The last position (d,) m."""
        return self.position[-1]

    @property
    def speed(self) -> np.ndarray:
        """Hand speed (N,) m/s."""
        return np.linalg.norm(self.velocity, axis=1)

    def __len__(self) -> int:
        return len(self.time)


def min_jerk(tau: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk timing s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its derivatives.

    Args:
        tau: normalised time τ = t / T (dimensionless), a number or an array; clipped to [0, 1].

    Returns:
        (s, ds/dτ, d²s/dτ²), each shaped like `tau`: the fraction of the way covered (0 to 1)
        and its first two derivatives with respect to τ.
    """
    t = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    t2 = t * t
    s = t2 * t * (10.0 - 15.0 * t + 6.0 * t2)
    ds = 30.0 * t2 * (1.0 - t) ** 2
    dds = 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t)
    return s, ds, dds


def time_grid(duration: float, dt: float) -> np.ndarray:
    """The control steps of a movement.

    Args:
        duration: movement time (s, > 0).
        dt: step (s, > 0); must divide `duration` into a whole number (>= 2) of steps.

    Returns:
        t = 0, dt, ..., duration (s), shape (steps + 1,).

    Raises:
        ArmikError: unless dt divides duration into >= 2 steps.
    """
    duration, dt = _positive("duration", duration), _positive("dt", dt)
    ratio = duration / dt
    steps = round(ratio)
    if steps < 2 or abs(ratio - steps) > 1e-6 * ratio:
        raise ArmikError(f"dt = {dt:g} s must divide the duration {duration:g} s into a whole number "
                         f"(>= 2) of steps; got {ratio:.6g} steps")
    return np.arange(steps + 1) * dt


def plan_path(start: ArrayLike, target: ArrayLike, duration: float, dt: float,
              via: Sequence[ArrayLike] | np.ndarray | None = None,
              via_times: ArrayLike | None = None) -> HandPath:
    """The minimum-jerk hand path from `start` to `target` in `duration`, sampled every `dt`.

    Without via points: the straight line with x(τ) = x0 + D(10τ³ − 15τ⁴ + 6τ⁵) (Flash & Hogan
    1985); velocity and acceleration are zero at both ends, the peak speed is 1.875 |D| / T.
    With `via` (k points, m): the minimum-jerk path through them, passing via point i at
    `via_times[i]` (s, increasing, inside (0, duration)); by default the times split the
    duration in proportion to the straight-line lengths of the legs (Flash & Hogan instead pick
    the times that minimise the cost too; proportional times are close for similar legs).
    The path is one smooth movement through the via points (continuous position, velocity,
    acceleration, jerk and snap), at rest only at the two ends.

    Args:
        start: the hand's start position (2 or 3 values, m).
        target: the end position (m), as many values as `start`.
        duration: movement time (s, > 0).
        dt: sampling step (s); must divide `duration` into a whole number (>= 2) of steps.
        via: via points (k, d) m, or None.
        via_times: the times (s) of the via points, or None for the proportional default.

    Returns:
        The `HandPath` (positions m, velocities m/s, accelerations m/s² at t = 0, dt, ..., duration);
        kind "min_jerk" without via points, "via" with them.

    Raises:
        ArmikError: for bad points, times or a dt that does not divide the duration.
    """
    x0, xf = _point("start", start), _point("target", target)
    if xf.shape != x0.shape:
        raise ArmikError(f"start and target must have the same length, got {x0.size} and {xf.size}")
    t = time_grid(duration, dt)
    T = t[-1]
    if via is None or len(via) == 0:
        if via_times is not None:
            raise ArmikError("via_times given without via points")
        s, ds, dds = min_jerk(t / T)
        D = xf - x0
        return HandPath(t, x0 + np.outer(s, D), np.outer(ds / T, D), np.outer(dds / T**2, D))
    pts = np.array([_point(f"via[{i}]", p) for i, p in enumerate(via)])
    if pts.ndim != 2 or pts.shape[1] != x0.size:
        raise ArmikError(f"via points must have {x0.size} coordinates each, like start and target")
    knots = np.vstack([x0, pts, xf])
    if via_times is None:
        legs = np.linalg.norm(np.diff(knots, axis=0), axis=1)
        if legs.sum() == 0:
            frac = np.linspace(0.0, 1.0, len(knots))
        else:
            frac = np.concatenate([[0.0], np.cumsum(legs) / legs.sum()])
    else:
        vt = np.asarray(via_times, dtype=float).reshape(-1)
        if vt.shape != (len(pts),) or not np.all(np.isfinite(vt)):
            raise ArmikError(f"via_times must be {len(pts)} finite times (s), one per via point")
        frac = np.concatenate([[0.0], vt / T, [1.0]])
    if np.any(np.diff(frac) <= 0):
        raise ArmikError("via times must increase strictly inside (0, duration) "
                         "(and consecutive via points must differ when their times are derived from distances)")
    coef = _quintic_spline(frac, knots)
    pos, vel, acc = _eval_spline(coef, frac, t / T)
    return HandPath(t, pos, vel / T, acc / T**2, kind="via", via=pts)


def _quintic_spline(knots_t: np.ndarray, knots_x: np.ndarray) -> np.ndarray:
    """Coefficients (K, 6, d) of the minimum-jerk piecewise quintic through knots_x at knots_t.

    Segment k is p_k(u) = Σ c_ki uⁱ, u = τ − knots_t[k]. Conditions: rest (zero velocity and
    acceleration) at both ends, each knot passed, derivatives 1-4 continuous at interior knots
    (the optimality conditions of min ∫ x⁽³⁾² with positions fixed at the knots; Flash & Hogan
    1985, Appendix). 6K linear equations in 6K unknowns per coordinate.
    """
    K = len(knots_t) - 1
    h = np.diff(knots_t)
    A = np.zeros((6 * K, 6 * K))
    b = np.zeros((6 * K, knots_x.shape[1]))

    def deriv_row(r: int, u: float) -> np.ndarray:
        # d^r/du^r of [1, u, u², u³, u⁴, u⁵]
        row = np.zeros(6)
        for i in range(r, 6):
            row[i] = np.prod(np.arange(i - r + 1, i + 1)) * u ** (i - r)
        return row

    eq = 0
    for r, value in ((0, knots_x[0]), (1, 0.0), (2, 0.0)):  # start at rest
        A[eq, 0:6] = deriv_row(r, 0.0)
        b[eq] = value
        eq += 1
    last = 6 * (K - 1)
    for r, value in ((0, knots_x[-1]), (1, 0.0), (2, 0.0)):  # end at rest
        A[eq, last:last + 6] = deriv_row(r, h[-1])
        b[eq] = value
        eq += 1
    for k in range(1, K):  # interior knot between segments k-1 and k
        left, right = 6 * (k - 1), 6 * k
        A[eq, left:left + 6] = deriv_row(0, h[k - 1])
        b[eq] = knots_x[k]
        eq += 1
        A[eq, right:right + 6] = deriv_row(0, 0.0)
        b[eq] = knots_x[k]
        eq += 1
        for r in range(1, 5):
            A[eq, left:left + 6] = deriv_row(r, h[k - 1])
            A[eq, right:right + 6] = -deriv_row(r, 0.0)
            eq += 1
    return np.linalg.solve(A, b).reshape(K, 6, -1)


def _eval_spline(coef: np.ndarray, knots_t: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, ...]:
    """Position, d/dτ and d²/dτ² of the piecewise quintic at τ (each (N, d))."""
    seg = np.clip(np.searchsorted(knots_t, tau, side="right") - 1, 0, len(coef) - 1)
    u = (tau - knots_t[seg])[:, None]
    c = coef[seg]  # (N, 6, d)
    p = c[:, 0] + u * (c[:, 1] + u * (c[:, 2] + u * (c[:, 3] + u * (c[:, 4] + u * c[:, 5]))))
    v = c[:, 1] + u * (2 * c[:, 2] + u * (3 * c[:, 3] + u * (4 * c[:, 4] + u * 5 * c[:, 5])))
    a = 2 * c[:, 2] + u * (6 * c[:, 3] + u * (12 * c[:, 4] + u * 20 * c[:, 5]))
    return p, v, a


PathLike = HandPath | np.ndarray | Sequence[Sequence[float]] | Callable[[float], Sequence[float]]


def as_path(path: PathLike, duration: float, dt: float, dims: int | None = None) -> HandPath:
    """A user-given hand path on the control grid t = 0, dt, ..., duration.

    Velocity and acceleration are second-order finite differences of the positions.

    Args:
        path: a `HandPath` on that grid; an array (N, d) of positions (m) at N >= 2 equally
            spaced times from 0 to `duration` (resampled linearly if N differs from the grid:
            give it at the control step for smooth accelerations); or a function of time t (s)
            -> position (m).
        duration: movement time (s).
        dt: control step (s).
        dims: the number of coordinates d the path must have, or None for any.

    Returns:
        The `HandPath` (m, m/s, m/s²): `path` itself if it is one, else kind "samples" or "function".

    Raises:
        ArmikError: for anything else (wrong shape, non-finite positions, another time grid).
    """
    t = time_grid(duration, dt)
    if isinstance(path, HandPath):
        if len(path.time) != len(t) or np.abs(path.time - t).max() > 1e-9:
            raise ArmikError(f"the HandPath is sampled on another time grid (its duration {path.duration:g} s, "
                             f"dt {path.dt:g} s) than the reach (duration {duration:g} s, dt {dt:g} s)")
        _check_dims(path.position, dims)
        return path
    if callable(path):
        rows = []
        for ti in t:
            try:
                rows.append(np.asarray(path(float(ti)), dtype=float).reshape(-1))
            except (TypeError, ValueError) as exc:
                raise ArmikError(f"the path function failed at t = {ti:g} s: {exc}") from None
        if len({r.shape for r in rows}) != 1:
            raise ArmikError("the path function must return the same number of coordinates at every time")
        pos, kind = np.array(rows), "function"
    else:
        try:
            samples = np.asarray(path, dtype=float)
        except (TypeError, ValueError):
            raise ArmikError("path must be a HandPath, an (N, d) array of positions (m), "
                             "or a function of time") from None
        if samples.ndim != 2 or samples.shape[0] < 2:
            raise ArmikError(f"a path array must be (N, d) positions with N >= 2, got shape {samples.shape}")
        if samples.shape[0] == len(t):
            pos = samples.copy()
        else:
            ts = np.linspace(0.0, t[-1], samples.shape[0])
            pos = np.column_stack([np.interp(t, ts, samples[:, j]) for j in range(samples.shape[1])])
        kind = "samples"
    if not np.all(np.isfinite(pos)):
        raise ArmikError("the path has non-finite positions")
    _check_dims(pos, dims)
    vel = np.gradient(pos, dt, axis=0, edge_order=2)
    acc = np.gradient(vel, dt, axis=0, edge_order=2)
    return HandPath(t, pos, vel, acc, kind=kind)


def _check_dims(pos: np.ndarray, dims: int | None) -> None:
    if dims is not None and pos.shape[1] != dims:
        raise ArmikError(f"the path must have {dims} coordinates per point, got {pos.shape[1]}")


def _positive(name: str, value: Any) -> float:
    return positive(name, value, "s")


def _point(name: str, p: ArrayLike) -> np.ndarray:
    try:
        x = np.asarray(p, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ArmikError(f"{name} must be numbers (m), got {p!r}") from None
    if x.size not in (2, 3) or not np.all(np.isfinite(x)):
        raise ArmikError(f"{name} must be 2 or 3 finite numbers (m), got {p!r}")
    return x
