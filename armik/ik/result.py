"""What a solve returns: the one status enum (with the integer codes the compiled loop uses), the
per-iteration history and the result.

A history is one (rows, width) float block, a row per posture visited: row 0 is the start, then one
row per step taken (and, when a solve ends on a worse attempt than its best, a last row that repeats
the best posture, so that the history always ends at the returned q). Both loops write that block
(`ROW_LAYOUT`); `History` gives its columns as named arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np


class Status(StrEnum):
    """How a solve ended; the rules are in `armik.ik.rules` (one line each in the README)."""

    CONVERGED = "converged"
    UNREACHABLE = "unreachable"
    SINGULAR = "singular"
    MAX_ITER = "max_iter"
    TIME_LIMIT = "time_limit"

    @property
    def code(self) -> int:
        """The status's integer code in the compiled loop (`STATUS_CODES`)."""
        return STATUS_CODES[self]


STATUSES: tuple[Status, ...] = tuple(Status)
"""The statuses in code order: STATUSES[code] is the status with that code."""
STATUS_CODES: dict[Status, int] = {s: i for i, s in enumerate(STATUSES)}


def row_width(n: int, task_dims: int) -> int:
    """Floats per history row for n joints and task_dims position rows (see `ROW_LAYOUT`)."""
    return n + 6 + task_dims * n


ROW_LAYOUT = "q (n) rad | endpoint (3) m | distance m | orientation error rad | attempt | J (task_dims × n) m/rad"
"""The columns of a history row, in order."""


def singular_values(jacobians: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(σ_min, manipulability = Π σᵢ) per row of a (rows, m, n) stack of Jacobians; zeros when m > n.

    Args:
        jacobians: (rows, m, n) position Jacobians, m/rad.
    Returns:
        σ_min (rows,) m/rad and Yoshikawa's manipulability (rows,).
    """
    if len(jacobians) == 0 or jacobians.shape[1] > jacobians.shape[2]:
        return np.zeros(len(jacobians)), np.zeros(len(jacobians))
    s = np.linalg.svd(jacobians, compute_uv=False)
    return s[:, -1], np.prod(s, axis=1)


@dataclass(frozen=True, eq=False)
class History:
    """Per-row arrays of a solve; row 0 is the start, then one row per step taken.

    q (rows, n) rad; endpoint (rows, 3) m; distance (rows,) m, from the endpoint to the target (in
    the task plane for a planar arm); attempt (rows,) int: 0 for the first attempt, k after the k-th
    restart; orientation_error (rows,) rad, only when an orientation was asked for (else None);
    jacobians (rows, task_dims, n) m/rad: the position Jacobian of each row; sigma_min (rows,) m/rad
    and manipulability (rows,) of that Jacobian, computed on first access (one batched SVD).
    """

    q: np.ndarray
    endpoint: np.ndarray
    distance: np.ndarray
    attempt: np.ndarray
    orientation_error: np.ndarray | None = None
    jacobians: np.ndarray | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self.distance)

    @property
    def sigma_min(self) -> np.ndarray:
        """σ_min (rows,) m/rad of the position Jacobian of each row."""
        return self._singular()[0]

    @property
    def manipulability(self) -> np.ndarray:
        """Yoshikawa's manipulability Π σᵢ (rows,) of the position Jacobian of each row."""
        return self._singular()[1]

    def _singular(self) -> tuple[np.ndarray, np.ndarray]:
        cached = self.__dict__.get("_sv")
        if cached is None:
            J = self.jacobians if self.jacobians is not None else np.zeros((len(self), 0, 0))
            cached = self.__dict__["_sv"] = singular_values(J)
        return cached

    def to_columns(self, joint_names: tuple[str, ...] | list[str] = (), slides: tuple[int, ...] = ()
                   ) -> dict[str, np.ndarray]:
        """The history's columns, one (rows,) array each (row 0 = the start): what `to_frame` tabulates.

        Columns: `iteration` (the row), `attempt` (0, then k after the k-th restart), `<joint>_deg`
        (joint angles, degrees; `<joint>_m` for a slide joint), `endpoint_x_m`/`_y_m`/`_z_m` (m), `distance_m` (m),
        `sigma_min_m_per_rad` (m/rad), `manipulability`, and `orientation_error_rad` (rad) when the
        solve had an orientation target.

        Args:
            joint_names: a name per joint for the angle columns (default `q0_deg`, `q1_deg`, ...).
            slides: the indices of slide joints (`Arm.slides`).

        Returns:
            name -> (len(self),) array, in that order.
        """
        from armik import tables

        n = self.q.shape[1]
        columns: dict[Any, Any] = {"iteration": np.arange(len(self)), "attempt": self.attempt,
                                   tuple(tables.joint_columns(joint_names, n, "_deg", slides)):
                                       tables.readable(self.q, slides),
                                   tuple(tables.vector_columns("endpoint", "m")): self.endpoint,
                                   "distance_m": self.distance, "sigma_min_m_per_rad": self.sigma_min,
                                   "manipulability": self.manipulability}
        if self.orientation_error is not None:
            columns["orientation_error_rad"] = self.orientation_error
        return tables.flat(columns)

    def to_frame(self, joint_names: tuple[str, ...] | list[str] = ()) -> Any:
        """The history as a tidy pandas DataFrame, one row per posture visited (`to_columns`'s columns).

        Needs pandas (`pip install "armik[analysis]"`).

        Args:
            joint_names: a name per joint for the angle columns (default `q0_deg`, `q1_deg`, ...).

        Returns:
            The DataFrame (len(self) rows).

        Raises:
            ArmikError: without pandas.
        """
        from armik import tables

        return tables.frame(self.to_columns(joint_names))

    @classmethod
    def from_rows(cls, rows: np.ndarray, n: int, task_dims: int, orientation: bool) -> History:
        """The History whose arrays are views of a (rows, `row_width`) block (see `ROW_LAYOUT`).

        Args:
            rows: the block, one row per posture.
            n: joints; task_dims: position rows of the task (2 planar, 3 spatial).
            orientation: whether the solve had an orientation target (else orientation_error is None).
        Returns:
            The History (no copies but the attempt column as ints).
        """
        h = object.__new__(cls)  # the dataclass's __init__ only stores the fields; this does the same
        h.__dict__.update(q=rows[:, :n], endpoint=rows[:, n:n + 3], distance=rows[:, n + 3],
                          orientation_error=rows[:, n + 4] if orientation else None,
                          attempt=rows[:, n + 5].astype(np.int64),
                          jacobians=rows[:, n + 6:].reshape(len(rows), task_dims, n))
        return h


@dataclass(frozen=True, eq=False)
class IKResult:
    """The outcome of `armik.solve`.

    status: a `Status`; q (n,) rad: the returned posture (within the joint ranges when limits are
    on); error: endpoint distance to the target (m); iterations: steps taken in all; restarts:
    restarts used; method; history: see `History`; target (3,) m; q0 (n,) rad: the start (a copy);
    tol (m); orientation_error (rad) or None; joint_names; arm: the arm's name; note: what else the
    status needs said (e.g. that the body stopped the arm: `armik.constraints`), or ""; slides: the
    indices of slide joints (their q is m, not rad); target_orientation: the target orientation of a
    pose, (4,) unit quaternion (w, x, y, z), or None.
    """

    status: Status
    q: np.ndarray
    error: float
    iterations: int
    method: str
    history: History
    target: np.ndarray
    q0: np.ndarray
    tol: float
    restarts: int = 0
    orientation_error: float | None = None
    joint_names: tuple[str, ...] = ()
    arm: str = ""
    note: str = ""
    slides: tuple[int, ...] = ()
    target_orientation: np.ndarray | None = None

    @property
    def converged(self) -> bool:
        """Whether the status is converged."""
        return self.status is Status.CONVERGED

    @property
    def endpoint(self) -> np.ndarray:
        """Final endpoint position (3,) in m."""
        return self.history.endpoint[-1]

    def to_columns(self) -> dict[str, np.ndarray]:
        """The solve's columns, one array per column, one entry per iteration: what `to_frame` tabulates.

        Columns: `arm`, `method`, `status` (the final status, on every row), `target_x_m`/`_y_m`/`_z_m`
        (m), for a pose `target_qw`/`_qx`/`_qy`/`_qz` (its orientation, a unit quaternion), then
        `History.to_columns`'s with the joint names (`<joint>_deg`, degrees, or `<joint>_m` for a
        slide joint; `distance_m`, m; ...). The last row is the returned posture.

        Returns:
            name -> (len(history),) array, in that order.
        """
        from armik import tables

        target = np.zeros(3)
        given = np.asarray(self.target, dtype=float).ravel()[:3]
        target[:len(given)] = given
        front = {"arm": self.arm, "method": self.method, "status": self.status.value,
                 **{f"target_{a}_m": float(v) for a, v in zip("xyz", target, strict=True)}}
        if self.target_orientation is not None:
            front.update({f"target_q{a}": float(v) for a, v in zip("wxyz", self.target_orientation, strict=True)})
        return {**tables.repeated(front, len(self.history)), **self.history.to_columns(self.joint_names, self.slides)}

    def to_frame(self) -> Any:
        """The solve as a tidy pandas DataFrame, one row per iteration (row 0 = the start): `to_columns`.

        Needs pandas (`pip install "armik[analysis]"`).

        Returns:
            The DataFrame (len(history) rows).

        Raises:
            ArmikError: without pandas.
        """
        from armik import tables

        return tables.frame(self.to_columns())

    def __repr__(self) -> str:
        from armik import tables

        values = tables.readable(self.q, self.slides)
        shown = ", ".join(f"{v:.1f}" if j not in self.slides else f"{v:.3f} m" for j, v in enumerate(values))
        return (f"IKResult(status={self.status.value!r}, method={self.method!r}, error={self.error:.3g} m, "
                f"iterations={self.iterations}, restarts={self.restarts}, q=[{shown}] deg)")


def _deferred_history() -> property:
    """IKResult.history, which may be stored as (build, *args) and built on first access (a batch
    returns thousands of results; most are never asked for their history)."""

    def get(self: IKResult) -> History:
        h = self.__dict__["_history"]
        if type(h) is tuple:
            h = self.__dict__["_history"] = h[0](*h[1:])
        return h

    def set_(self: IKResult, value: Any) -> None:  # the dataclass __init__ (frozen: once)
        self.__dict__["_history"] = value

    return property(get, set_)


IKResult.history = _deferred_history()  # type: ignore[assignment]


def make_result(status: Status, q: np.ndarray, error: float, iterations: int, method: str, history: Any,
                target: np.ndarray, q0: np.ndarray, tol: float, restarts: int, orientation_error: float | None,
                joint_names: tuple[str, ...], arm: str, note: str = "", slides: tuple[int, ...] = (),
                target_orientation: np.ndarray | None = None) -> IKResult:
    """An IKResult without the dataclass's __init__ (which only stores the fields; this does the same,
    cheaper: a batch builds thousands). `history` may be a History or a deferred (build, *args)."""
    r = object.__new__(IKResult)
    r.__dict__.update(status=status, q=q, error=error, iterations=iterations, method=method, _history=history,
                      target=target, q0=q0, tol=tol, restarts=restarts, orientation_error=orientation_error,
                      joint_names=joint_names, arm=arm, note=note, slides=slides,
                      target_orientation=target_orientation)
    return r
