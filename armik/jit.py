"""The compiled fast path (optional): `armik.fast`'s loop compiled with numba, MuJoCo called from it.

`armik.fast` removes numpy's overhead but is still Python: a step costs 10-20 µs, ten times
MuJoCo's own kinematics and Jacobian. Here one attempt of the loop (from a start posture until
it converges, runs out of steps or stalls) is one compiled function (`armik._jit_kernel`): it
writes `qpos`, calls `mj_kinematics`, `mj_comPos` and `mj_jacSite` of the libmujoco that the
`mujoco` package loaded (linked by symbol name, on `MjModel._address` / `MjData._address`), and
does the arithmetic of `armik.fast` in the same order: the closed-form m×m solves where they are
accurate, and the reference's SVD formulas (numba's LAPACK) where they are not (an
ill-conditioned or rank-deficient JJᵀ, Jᵀe ≈ 0). Python keeps what happens between attempts (the
seeded restarts, the best posture, the status), so the random restarts are numpy's, exactly.

When it is used: numba is installed (`pip install numba`; not a dependency of armik), libmujoco
is found next to the `mujoco` package, the environment does not set `ARMIK_JIT=0`, `ENABLED` is
True, and the method is one of `COMPILED`. Otherwise the solve runs on `armik.fast`: the results
are the same to rounding either way (tests/test_fast.py). If the kernel fails to compile or run,
a RuntimeWarning says so and armik.fast takes over for the rest of the process. The first use
compiles the kernel (5-10 s) and caches it on disk (numba's `cache=True`; then ~0.5 s to load).
"""

from __future__ import annotations

import glob
import inspect
import math
import os
import time
import weakref
from typing import Any

import numpy as np

from armik.arm import Arm
from armik.fast import Outcome

COMPILED: dict[str, int] = {"transpose": 0, "pinv": 1, "svd": 2, "truncated": 3, "dls": 4, "adaptive_dls": 5,
                            "sdls": 6}
"""The methods the kernel runs (method name -> its code in the kernel)."""

CONVERGED, MAX_ITER, STALLED, ABORT, CLOSEST = 0, 1, 2, 3, 4
_KAPPA_MAX = 1e4  # armik.fast.KAPPA_MAX
_ARMIJO = 0.1
_RANK_EPS = 1e-13  # armik.inverses._RANK_EPS

ENABLED = True
"""Set False to run `armik.fast` instead (the tests compare both); `ARMIK_JIT=0` does it for a process."""

LIBMUJOCO = ""  # the path of libmujoco, set on loading

STATS = {"compiled": 0, "deferred": 0, "kernel_s": 0.0}
"""Solves run compiled, solves the kernel deferred to `armik.fast` (counted always), and the time
spent inside the kernel (s; summed only while TIME_KERNEL is True, for the benchmark)."""
TIME_KERNEL = False
_kernel = None
_state = "unloaded"  # "unloaded" | "ready" | "unavailable"
unavailable_reason = ""


def available() -> bool:
    """Whether the compiled kernel can run here (loads numba and libmujoco, and compiles, on first call)."""
    if not ENABLED:
        return False
    _load()
    return _state == "ready"


def _libmujoco_path() -> str | None:
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(folder, pattern)))
        if found:
            return found[0]
    return None


def _load() -> None:
    global _kernel, _state, unavailable_reason
    if _state != "unloaded":
        return
    _state = "unavailable"
    if os.environ.get("ARMIK_JIT", "1") == "0":
        unavailable_reason = "ARMIK_JIT=0"
        return
    try:
        import numba  # noqa: F401
    except ImportError:
        unavailable_reason = "numba is not installed"
        return
    except Exception as exc:  # an installed numba that cannot load here (e.g. a numpy it does not support)
        unavailable_reason = f"numba does not load: {type(exc).__name__}: {exc}"
        return
    if numba.config.DISABLE_JIT:  # the kernel would run as Python, without its MuJoCo calls
        unavailable_reason = "NUMBA_DISABLE_JIT is set"
        return
    path = _libmujoco_path()
    if path is None:
        unavailable_reason = "libmujoco not found next to the mujoco package"
        return
    global LIBMUJOCO
    LIBMUJOCO = path
    try:
        from armik import _jit_kernel

        _kernel = _jit_kernel.kernel
    except Exception as exc:  # a numba or ctypes problem: run on armik.fast
        unavailable_reason = f"could not build the kernel: {exc}"
        return
    _state = "ready"


def compiled_floor_us(arm: Arm, calls: int = 20000, repeats: int = 7) -> float | None:
    """mj_kinematics + mj_comPos + mj_jacSite per call (µs) from compiled code, median of repeats; None
    without the kernel."""
    if not available():
        return None
    import statistics

    from armik import _jit_kernel

    jac = np.empty((3, arm.model.nv))
    args = (arm.model._address, arm.data._address, jac, arm.site_id)
    _jit_kernel.floor_loop(*args, 10)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _jit_kernel.floor_loop(*args, calls)
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(times)


def _disable(reason: str) -> None:
    global _state, unavailable_reason
    _state, unavailable_reason = "unavailable", reason
    import warnings

    warnings.warn(f"armik: compiled path off ({reason}); solving on armik.fast", RuntimeWarning, stacklevel=3)


def method_params(method: str, params: dict[str, Any]) -> tuple[float, float, float] | None:
    """(p0, p1, kappa) for the kernel (see its `step`), or None for a method it does not run. `method`
    names the reference inverse; an option missing from `params` takes that function's default."""
    if method not in COMPILED:
        return None
    from armik import inverses

    def opt(name: str) -> Any:
        if name in params:
            return params[name]
        return inspect.signature(getattr(inverses, method)).parameters[name].default

    if method == "transpose":
        return 0.0, 0.0, _KAPPA_MAX
    if method == "pinv":
        tol = opt("halving_tol")
        return (-1.0 if tol is None else tol), 0.0, (_KAPPA_MAX if tol is None or tol >= 1e-9 else 0.0)
    if method == "svd":
        rcond = opt("rcond")
        return rcond, 0.0, (_KAPPA_MAX if rcond <= 1e-3 else 0.0)
    if method == "truncated":
        t = opt("threshold")
        return t, 0.0, (_KAPPA_MAX if t == 0 else min(_KAPPA_MAX, 0.5 / t**2))
    if method == "dls":
        return opt("damping"), 0.0, _KAPPA_MAX
    if method == "adaptive_dls":
        return opt("damping_max"), opt("epsilon"), _KAPPA_MAX
    return (opt("gamma_max"), 0.0, _KAPPA_MAX) if opt("effectors") == 1 else None  # sdls


class Rows:
    """The history rows of consecutive solves, one after another in one set of arrays.

    `solve_many`'s worker processes pass one to `solve_position` (through `armik.solve`'s private
    `_rows`) for a chunk of targets: the kernel writes each solve's rows straight into it, the
    Outcome's history arrays are views of them, and the worker sends `used_rows()` as they are,
    with no per-solve copies nor a concatenation. `solves` counts the solves whose rows it holds."""

    def __init__(self, arm: Arm, capacity: int = 4096):
        self.n, self.task_dims = arm.n, arm.task_dims
        self.used = self.solves = self.capacity = 0
        self._grow(capacity)

    def _grow(self, capacity: int) -> None:
        """Arrays of `capacity` rows, holding the rows so far (earlier views keep the old arrays)."""
        old, used = (self.q, self.x, self.d, self.a, self.J) if self.capacity else (), self.used
        self.q, self.x = np.empty((capacity, self.n)), np.empty((capacity, 3))
        self.d, self.a = np.empty(capacity), np.empty(capacity, dtype=np.int64)
        self.J = np.empty((capacity, self.task_dims, self.n))
        for new, was in zip((self.q, self.x, self.d, self.a, self.J), old):
            new[:used] = was[:used]
        self.capacity = capacity

    def clear(self) -> None:
        self.used = self.solves = 0

    def reserve(self, rows: int) -> tuple[np.ndarray, ...]:
        """(q, endpoint, distance, attempt, jacobian) from the first free row, at least `rows` long."""
        if self.used + rows > self.capacity:
            self._grow(max(2 * self.capacity, self.used + rows))
        a = self.used
        if a == 0:  # the whole arrays (a solve's own workspace is always here): no views to make
            return self.q, self.x, self.d, self.a, self.J
        return self.q[a:], self.x[a:], self.d[a:], self.a[a:], self.J[a:]

    def take(self, rows: int) -> None:
        """A solve has kept its first `rows` reserved rows."""
        self.used += rows
        self.solves += 1

    def used_rows(self) -> tuple[np.ndarray, ...]:
        """(q, endpoint, distance, attempt, jacobian) of every solve so far, in order."""
        u = self.used
        return self.q[:u], self.x[:u], self.d[:u], self.a[:u], self.J[:u]


class _Workspace:
    """Per-arm buffers of the kernel, reused from solve to solve; `rows` holds one solve's history
    at a time (grown when a budget needs more rows)."""

    def __init__(self, arm: Arm):
        self.qadr = arm.qpos_adr.astype(np.int64)
        self.dofs = arm.dof_adr.astype(np.int64)
        self.jac = np.empty((3, arm.model.nv))
        self.base = arm.base[: arm.task_dims].tolist()
        self.rows = Rows(arm, 64)


_WORKSPACES: weakref.WeakKeyDictionary[Arm, _Workspace] = weakref.WeakKeyDictionary()


def solve_position(arm: Arm, target: np.ndarray, q0: np.ndarray, method: str, params: dict[str, Any],
                   damping_option: str | None, tol: float, max_iter: int, lower: np.ndarray, upper: np.ndarray,
                   restarts: int, seed: int, cap: float, clamp: float, line_search: bool, singular_tol: float,
                   stall_window: int, stall_rtol: float, stall_qtol: float, within_reach: bool, floor: float,
                   closest_tol: float, into: Rows | None = None):
    """`armik.fast.solve_position` with each attempt compiled; an `armik.fast.Outcome`, or None when a
    step needs the reference inverse (then the caller runs `armik.fast`). With `into`, the history
    is written into it and the Outcome's history arrays are views of it (else they are copies of
    the arm's workspace). Not thread-safe for one Arm (nor is its MjData)."""
    if _state != "ready" and not available():
        return None
    p = method_params(method, params)
    if p is None or not ENABLED:
        return None
    ws = _WORKSPACES.get(arm)
    if ws is None:
        ws = _WORKSPACES[arm] = _Workspace(arm)
    need = max_iter + min(restarts, max_iter) + 2  # a restart costs a unit of the budget
    H = H_q, H_x, H_d, H_a, H_J = (ws.rows if into is None else into).reserve(need)  # ws.rows: from row 0 always
    m, d = arm.model, arm.data
    rows = arm.task_dims
    P = np.array([p[0], p[1], p[2], tol, cap, clamp, 1e-3 * arm.max_reach, stall_rtol, stall_qtol,
                  floor if not within_reach else -1.0, closest_tol])
    ints = np.array([max_iter, line_search, stall_window, damping_option is not None, COMPILED[method],
                     rows, arm.site_id, 0, 0, 0, 0, 0], dtype=np.int64)  # [7:] attempt, iterations, row, best_row, code
    best = np.array([math.inf])
    tgt = _f64(target)
    args = (m._address, d._address, d.qpos, d.site_xpos, ws.jac, ws.qadr, ws.dofs, tgt)
    lower, upper = _f64(lower), _f64(upper)
    tail = (lower, upper, P, ints, best, H_q, H_x, H_d, H_a, H_J)
    q = _f64(q0)
    rng = None
    status = None
    while True:
        try:
            if TIME_KERNEL:
                t0 = time.perf_counter()
                _kernel(*args, q, *tail)
                STATS["kernel_s"] += time.perf_counter() - t0
            else:
                _kernel(*args, q, *tail)
        except Exception as exc:  # numba could not compile or run it here: armik.fast from now on
            _disable(f"the kernel failed: {type(exc).__name__}: {str(exc)[:200]}")
            return None
        code = ints[11]
        if code == ABORT:
            STATS["deferred"] += 1
            return None
        if code == CONVERGED:
            status = "converged"
            break
        if code == MAX_ITER:
            status = "max_iter"
            break
        if code == CLOSEST:
            status = "unreachable"  # at the least error any posture can have (armik.solve)
            break
        # stalled: the rules of armik.solve
        if not within_reach:
            from armik.solve import stationary

            r = int(ints[9]) - 1
            if H_d[r] - floor <= tol:
                status = "unreachable"  # within tol of the least possible error
                break
            if not stationary(H_J[r], (target - H_x[r])[:rows], H_q[r], lower, upper):
                break  # no restart mends this stall; status from the best below
        if ints[7] >= restarts or ints[8] + ints[7] >= max_iter:
            break
        ints[7] += 1
        if rng is None:
            rng = np.random.default_rng(seed)
        q = np.ascontiguousarray(np.clip(arm.random_q(rng), lower, upper))
    k, iterations, best_row = int(ints[9]), int(ints[8]), int(ints[10])
    if status is None or (status != "converged" and best[0] < H_d[k - 1]):
        if best[0] < H_d[k - 1]:  # return the best posture; the history's last row repeats it
            _record_best(arm, ws, H, k, best_row)
            k += 1
    if into is None:
        H_q, H_x, H_d, H_a, Js = H_q[:k].copy(), H_x[:k].copy(), H_d[:k].copy(), H_a[:k].astype(int), H_J[:k].copy()
    else:  # the rows stay where they are
        H_q, H_x, H_d, H_a, Js = H_q[:k], H_x[:k], H_d[:k], H_a[:k], H_J[:k]
        into.take(k)
    if status is None:
        status = _classify(arm, Js[-1], H_q[k - 1], H_x[k - 1], target, lower, upper, within_reach, singular_tol,
                           floor, tol)
    STATS["compiled"] += 1
    # the error is the last row's distance: the same FK and formula as armik.fast's final error
    return Outcome(status, H_q[k - 1].copy(), float(H_d[k - 1]), iterations, int(ints[7]), H_q, H_x, H_d, H_a, Js)


def _classify(arm: Arm, J: np.ndarray, q: np.ndarray, x: np.ndarray, target: np.ndarray, lower: np.ndarray,
              upper: np.ndarray, within_reach: bool, singular_tol: float, floor: float, tol: float) -> str:
    """`armik.solve.final_status` of the returned posture (shared by the fast paths)."""
    from armik.solve import final_status

    e = (target - x)[: arm.task_dims]
    return final_status(J, e, q, lower, upper, within_reach, float(np.linalg.norm(e)) - floor, tol,
                        singular_tol).value


def _f64(a: np.ndarray) -> np.ndarray:
    """a as a C-contiguous float64 array (the kernel's one signature), without a copy when it is one."""
    return a if a.dtype == np.float64 and a.flags.c_contiguous else np.ascontiguousarray(a, dtype=np.float64)


def _record_best(arm: Arm, ws: _Workspace, H: tuple[np.ndarray, ...], k: int, best_row: int) -> None:
    """Append the row that repeats the best posture to the history arrays H (as `armik.fast` does);
    leaves arm.data there."""
    import mujoco

    H_q, H_x, H_d, H_a, H_J = H
    q = H_q[best_row].copy()
    arm.set_q(q)
    mujoco.mj_comPos(arm.model, arm.data)
    mujoco.mj_jacSite(arm.model, arm.data, ws.jac, None, arm.site_id)
    H_q[k] = q
    H_x[k] = arm.endpoint()
    H_d[k] = H_d[best_row]
    H_a[k] = H_a[best_row]
    H_J[k] = ws.jac[: arm.task_dims][:, ws.dofs]
