"""Ctrl-C and SIGTERM as interruptions: the signal is remembered, then raised as an exception.

SIGTERM raises :class:`Terminated` (a KeyboardInterrupt), so the same clean-up runs (rows
flushed, summary written, temporary folders removed). A signal that arrives during a call into
an FMU is held: pythonfmu runs the FMU's Python code in this interpreter, and an exception
raised there ends the call as fmi2Fatal, after which FMI 2.0 allows no call at all, not even
fmi2FreeInstance; pythonfmu's library left that way corrupted the heap at exit. So is one that
arrives while a recorder records or writes a row, and one in a finalizer (``__del__``), where
Python would print the exception and drop it. The run raises a held signal at its next
:func:`check` (:class:`Checkpoint` does at every recorded row); a signal stays received until
the interruption has been reported.
"""

import signal
import threading
from contextlib import contextmanager

#: Exit status of a process ended by a signal it handled: 128 + the signal's number (shell convention).
EXIT_SIGINT, EXIT_SIGTERM = 128 + signal.SIGINT, 128 + signal.SIGTERM
_RECEIVED = []                  # the signals received and not yet reported (forget())


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM."""


#: Modules whose code a signal does not interrupt (it is held, and raised by the next check()):
#: calls into an FMU and callbacks from it (pythonfmu would turn the exception into fmi2Fatal),
#: and the recorders (a row half recorded, a block half written to the CSV writer's pipe).
HELD_IN = ("triwheel.orchestration.core.fmu_slave", "triwheel.orchestration.core.fmu_calls",
           "triwheel.orchestration.core.recorder", "triwheel.orchestration.study.analysis_recorder")


def _handler(signum, frame):
    _RECEIVED.append(signum)
    if not _held_here(frame):
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _held_here(frame) -> bool:
    """Whether ``frame`` is in code of :data:`HELD_IN` or in a finalizer (Python would print the
    exception and drop it)."""
    while frame is not None:
        if frame.f_globals.get("__name__") in HELD_IN or frame.f_code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


def check() -> None:
    """Raise the interruption of a signal received and not yet reported (held during an FMU call,
    or dropped where it was raised), if any."""
    if _RECEIVED:
        raise_received()


class Checkpoint:
    """An observer of the execution that raises a held interruption at every ``every`` ticks."""

    def __init__(self, every: int):
        self.every = every

    def observe(self, k, t, values) -> None:
        check()


def received():
    """The first signal received and not yet reported (see :func:`forget`), or None."""
    return _RECEIVED[0] if _RECEIVED else None


def raise_received():
    """Raise the interruption of the signal received (an error it caused is reported as it)."""
    raise Terminated() if received() == signal.SIGTERM else KeyboardInterrupt()


def forget() -> None:
    """Forget the signals received so far (they have been reported)."""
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
    """SIGINT and SIGTERM handled within the block (main thread only), the previous handlers after it.

    A signal received before the block and not yet reported (held in an FMU call the command line
    made, or dropped by a finalizer it was raised in) is the block's to raise at its first
    :func:`check`; the signals are forgotten when the block ends with the interruption (reported).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    install()
    try:
        yield
    except KeyboardInterrupt:
        forget()
        raise
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


def description(signum) -> str:
    return {signal.SIGINT: "interrupted (SIGINT)", signal.SIGTERM: "interrupted (SIGTERM)"}.get(
        signum, "interrupted")
