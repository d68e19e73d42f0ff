"""The one exception type for a user's mistake (bad input, unknown name, missing file), and a check.

It subclasses ValueError so that plain `except ValueError` works; the command line turns it
into one line on stderr and exit code 2.
"""


class ArmikError(ValueError):
    """A problem with what the user asked for; the message names it and how to fix it."""


def positive(name: str, value, unit: str = "") -> float:
    """value as a positive finite float, or ArmikError naming `name` (and its unit, e.g. "s")."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArmikError(f"{name} must be a number{' of ' + unit if unit else ''}, got {value!r}") from None
    if not (v > 0 and v != float("inf")):
        raise ArmikError(f"{name} must be positive and finite{' (' + unit + ')' if unit else ''}, got {value!r}")
    return v
