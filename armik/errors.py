"""The one exception type for a user's mistake (bad input, unknown name, missing file), the input checks
every entry point shares (`positive`, `real_array`; the solve options' in `armik.ik.options`, output
paths in `armik.files`), and the exceptions of an interrupted or failed batch (`solve_many`), which
keep the finished results.

It subclasses ValueError so that plain `except ValueError` works; the command line turns it
into one line on stderr and exit code 2.
"""

import math
from typing import Any

import numpy as np


class ArmikError(ValueError):
    """A problem with what the user asked for; the message names it and how to fix it."""


def real_number(name: str, value: Any, unit: str = "") -> float:
    """value as a float, if it is one real number: an int or float (numpy's too), not a bool, complex,
    string or array (which `float()` would take or coerce without a word).

    Args:
        name: what the value is, for the error message; value: anything; unit: its unit ("s", "m") or "".

    Returns:
        The value as a float, in the caller's unit (may be nan or inf: the caller checks its range).

    Raises:
        ArmikError: naming `name` (and `unit`) for anything but one real number.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ArmikError(f"{name} must be a number{' of ' + unit if unit else ''}, got {value!r}")
    try:
        return float(value)
    except OverflowError:  # an int beyond float's range
        return math.copysign(math.inf, value)


def positive(name: str, value: Any, unit: str = "") -> float:
    """Check that a value is a positive finite number.

    Args:
        name: what the value is, for the error message.
        value: one real number (`real_number`).
        unit: its unit (e.g. "s", "m") for the error message, or "".

    Returns:
        The value as a float, in the caller's unit.

    Raises:
        ArmikError: naming `name` (and `unit`) if the value is not a positive finite number.
    """
    v = real_number(name, value, unit)
    if not (v > 0 and v != float("inf")):
        raise ArmikError(f"{name} must be positive and finite{' (' + unit + ')' if unit else ''}, got {value!r}")
    return v


def real_array(value: Any, name: str, want: str) -> np.ndarray:
    """value as a new float64 array of real numbers: no complex, bool, object or string arrays (numpy
    would drop an imaginary part or read True as 1 without a word).

    Args:
        value: an array-like; name: what it is, for the message; want: what it must be ("3 numbers (m)").

    Returns:
        The values as a float64 array of value's shape (a copy: the caller's array is never aliased).

    Raises:
        ArmikError: naming `name` and `want` for anything but real numbers (an empty array passes).
    """
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        raise ArmikError(f"{name} must be {want}") from None
    if a.dtype.kind not in "fiu" and not (a.size == 0 and a.dtype.kind in "fiub"):
        raise ArmikError(f"{name} must be {want} (real numbers), got {a.dtype} of shape {a.shape}")
    return np.array(a, dtype=np.float64)


class SolveManyInterrupted(KeyboardInterrupt):
    """Ctrl-C during `solve_many`; `results` (input order) holds what finished, None elsewhere."""

    def __init__(self, results: list[Any]):
        self.results = results
        super().__init__(f"solve_many interrupted: {self.completed} of {len(results)} targets solved")

    @property
    def completed(self) -> int:
        """How many targets were solved."""
        return sum(r is not None for r in self.results)


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C during `simulate_reach`; `result` is the part simulated (a `SimResult` of the steps done,
    status `max_iter` unless it already converged), or None when it came before the physics."""

    def __init__(self, result: Any, steps: int, total: int):
        self.result, self.steps, self.total = result, steps, total
        super().__init__(f"simulate_reach interrupted after {steps} of {total} steps")


class SolveManyFailed(ArmikError):
    """A chunk of `solve_many` failed; `results` holds what finished (None elsewhere), `span` the
    (start, stop) indices of the chunk that failed."""

    def __init__(self, message: str, results: list[Any], span: tuple[int, int]):
        super().__init__(message)
        self.results, self.span = results, span
