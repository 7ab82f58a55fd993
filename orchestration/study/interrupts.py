"""Ctrl-C and SIGTERM as interruptions: the signal is remembered, then raised as an exception.

An interrupt that lands inside an FMU's Python code (pythonfmu runs it in this interpreter)
is caught there and comes back as a failed FMI call; :func:`received` tells the run it was
an interruption all the same. SIGTERM raises :class:`Terminated` (a KeyboardInterrupt), so the
same clean-up runs (rows flushed, summary written, temporary folders removed).
"""

import signal
import threading
from contextlib import contextmanager

#: Exit status of a process ended by a signal it handled: 128 + the signal's number (shell convention).
EXIT_SIGINT, EXIT_SIGTERM = 128 + signal.SIGINT, 128 + signal.SIGTERM
_RECEIVED = []


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM."""


def _handler(signum, frame):
    _RECEIVED.append(signum)
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def received():
    """The first signal received since :func:`install` (or :func:`forget`), or None."""
    return _RECEIVED[0] if _RECEIVED else None


def raise_received():
    """Raise the interruption of the signal received (an error it caused is reported as it)."""
    raise Terminated() if received() == signal.SIGTERM else KeyboardInterrupt()


def forget() -> None:
    _RECEIVED.clear()


def install() -> None:
    """Handle SIGINT and SIGTERM from now on (main thread only; elsewhere nothing happens). A signal
    this process was started with ignored (``nohup``, a shell's background job) stays ignored."""
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(signum) is not signal.SIG_IGN:
                signal.signal(signum, _handler)


@contextmanager
def handled():
    """SIGINT and SIGTERM handled within the block (main thread only), the previous handlers after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    forget()
    install()
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


def description(signum) -> str:
    return {signal.SIGINT: "interrupted (SIGINT)", signal.SIGTERM: "interrupted (SIGTERM)"}.get(
        signum, "interrupted")
