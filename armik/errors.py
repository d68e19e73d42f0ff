"""The one exception type for a user's mistake (bad input, unknown name, missing file), a check, and the
exceptions of an interrupted or failed batch (`solve_many`), which keep the finished results.

It subclasses ValueError so that plain `except ValueError` works; the command line turns it
into one line on stderr and exit code 2.
"""

from typing import Any


class ArmikError(ValueError):
    """A problem with what the user asked for; the message names it and how to fix it."""


def positive(name: str, value: Any, unit: str = "") -> float:
    """Check that a value is a positive finite number.

    Args:
        name: what the value is, for the error message.
        value: anything `float()` takes.
        unit: its unit (e.g. "s", "m") for the error message, or "".

    Returns:
        The value as a float, in the caller's unit.

    Raises:
        ArmikError: naming `name` (and `unit`) if the value is not a positive finite number.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArmikError(f"{name} must be a number{' of ' + unit if unit else ''}, got {value!r}") from None
    if not (v > 0 and v != float("inf")):
        raise ArmikError(f"{name} must be positive and finite{' (' + unit + ')' if unit else ''}, got {value!r}")
    return v


class SolveManyInterrupted(KeyboardInterrupt):
    """Ctrl-C during `solve_many`; `results` (input order) holds what finished, None elsewhere."""

    def __init__(self, results: list[Any]):
        self.results = results
        super().__init__(f"solve_many interrupted: {self.completed} of {len(results)} targets solved")

    @property
    def completed(self) -> int:
        """How many targets were solved."""
        return sum(r is not None for r in self.results)


class SolveManyFailed(ArmikError):
    """A chunk of `solve_many` failed; `results` holds what finished (None elsewhere), `span` the
    (start, stop) indices of the chunk that failed."""

    def __init__(self, message: str, results: list[Any], span: tuple[int, int]):
        super().__init__(message)
        self.results, self.span = results, span
