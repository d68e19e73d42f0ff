"""The one exception type for a user's mistake (bad input, unknown name, missing file).

It subclasses ValueError so that plain `except ValueError` works; the command line turns it
into one line on stderr and exit code 2.
"""


class ArmikError(ValueError):
    """A problem with what the user asked for; the message names it and how to fix it."""
