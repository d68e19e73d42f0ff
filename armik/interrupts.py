"""Ctrl-C that something swallowed: a count of the SIGINTs the process received, to tell a lost
interrupt from none.

Python raises KeyboardInterrupt wherever the main thread is when the signal's handler runs. Where
that is inside code that drops exceptions, the interrupt is lost: a finalizer (`__del__`, a weakref
callback: "Exception ignored in ..."), or daqp's Cython solve, which turns it into a ValueError or
no solution (about 1 in 150 SIGINTs during mink's solves, measured with a timer signal). A long
loop (`armik compare`, `armik bench`, mink's solve) takes a `mark()` when it starts and calls
`check(mark)` as it goes: if a SIGINT has been counted since, it raises the KeyboardInterrupt that
went missing, so that Ctrl-C always stops the run and keeps what it finished.
"""

from __future__ import annotations

import signal
import threading
from typing import Any

_COUNT = [0]


def install() -> None:
    """Wrap Python's default SIGINT handler so that it counts, raising KeyboardInterrupt as before (in
    the main thread, where a handler can be set, and only if nobody has set another one)."""
    if (signal.getsignal(signal.SIGINT) is signal.default_int_handler
            and threading.current_thread() is threading.main_thread()):
        signal.signal(signal.SIGINT, _count_then_interrupt)


def _count_then_interrupt(signum: int, frame: Any) -> None:
    _COUNT[0] += 1
    signal.default_int_handler(signum, frame)


def mark() -> int:
    """The SIGINTs counted so far (install() first: without it nothing is counted).

    Returns:
        The count, for `check` and `since`.
    """
    return _COUNT[0]


def since(start: int) -> bool:
    """Whether a SIGINT has been counted since `mark()` gave `start`."""
    return _COUNT[0] != start


def check(start: int) -> None:
    """Raise KeyboardInterrupt if a SIGINT came since `mark()` gave `start` and its KeyboardInterrupt did
    not reach the caller (it would have left the caller's loop): it was swallowed on the way.

    Args:
        start: the count `mark()` returned when the loop began.
    """
    if _COUNT[0] != start:
        raise KeyboardInterrupt("interrupted (a Ctrl-C that was swallowed on its way, raised again)")
