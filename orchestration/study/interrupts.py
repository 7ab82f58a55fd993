"""Ctrl-C, SIGTERM and SIGHUP as interruptions: the signal is remembered, then raised as an exception.

SIGTERM and SIGHUP raise :class:`Terminated` (a KeyboardInterrupt), so the same clean-up runs
(rows flushed, summary written, temporary folders removed). A signal that arrives inside the
core's critical section (``core.slave.CRITICAL``: calls into FMUs and the execution's loop,
recorders included) is held: pythonfmu runs the FMU's Python code in this interpreter, and an
exception raised there ends the call as fmi2Fatal, after which FMI 2.0 allows no call at all,
not even fmi2FreeInstance; pythonfmu's library left that way corrupted the heap at exit. The run
raises a held signal at its next :func:`check` (:class:`Checkpoint` does at every recorded row).
A signal stays received until the interruption has been reported, so one that Python dropped
(raised in a finalizer, ``__del__``) is raised at the next check too; its "Exception ignored"
is not printed.
"""

import signal
import sys
import threading
from contextlib import contextmanager

from ..core.slave import in_critical_section

#: The signals handled: Ctrl-C, termination (systemd, batch schedulers, kill), a closed terminal.
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: Exit status of a process ended by a signal it handled: 128 + the signal's number (shell convention).
EXIT_SIGINT, EXIT_SIGTERM, EXIT_SIGHUP = 128 + signal.SIGINT, 128 + signal.SIGTERM, 128 + signal.SIGHUP
_RECEIVED: list = []            # the signals received and not yet reported (forget())


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM or SIGHUP (``signum``)."""

    def __init__(self, signum=signal.SIGTERM):
        super().__init__()
        self.signum = signum


def _handler(signum, frame):
    _RECEIVED.append(signum)
    if not in_critical_section():
        raise exception_of(signum)


def exception_of(signum) -> KeyboardInterrupt:
    """The exception a signal is raised as."""
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def signal_of(exc: KeyboardInterrupt) -> int:
    """The signal an interruption stands for (SIGINT for a plain KeyboardInterrupt)."""
    return getattr(exc, "signum", signal.SIGINT)


def _unraisable(hook):
    """sys.unraisablehook that stays silent about an interruption Python dropped in a finalizer
    (it is still received, and raised at the next check)."""
    def quiet(unraisable):
        if isinstance(unraisable.exc_value, KeyboardInterrupt) and _RECEIVED:
            return
        hook(unraisable)
    quiet.triwheel = True                  # type: ignore[attr-defined]  # marks the hook as this module's
    return quiet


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


@contextmanager
def importing():
    """Imports a signal must not cut in half (a half-imported library fails in its finalizers at
    exit): a signal is held while they run and raised after them."""
    from ..core.slave import CRITICAL
    with CRITICAL:
        yield
    check()


def received():
    """The first signal received and not yet reported (see :func:`forget`), or None."""
    return _RECEIVED[0] if _RECEIVED else None


def raise_received():
    """Raise the interruption of the signal received (an error it caused is reported as it)."""
    raise exception_of(received())


def forget() -> None:
    """Forget the signals received so far (they have been reported)."""
    _RECEIVED.clear()


def install() -> None:
    """Handle the :data:`SIGNALS` from now on (main thread only; elsewhere nothing happens). A
    signal this process was started with ignored (``nohup``, a shell's background job) stays
    ignored."""
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            if signal.getsignal(signum) is not signal.SIG_IGN:
                signal.signal(signum, _handler)
        if not getattr(sys.unraisablehook, "triwheel", False):
            sys.unraisablehook = _unraisable(sys.unraisablehook)


@contextmanager
def handled():
    """The :data:`SIGNALS` handled within the block (main thread only), the previous handlers after it.

    A signal received before the block and not yet reported (held in an FMU call the command line
    made, or dropped by a finalizer it was raised in) is the block's to raise at its first
    :func:`check`; the signals are forgotten when the block ends with the interruption (reported).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in SIGNALS}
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
    """'interrupted (SIGTERM)' and the like, for a summary's error."""
    return f"interrupted ({signal.Signals(signum).name})" if signum in SIGNALS else "interrupted"


def exit_code(signum) -> int:
    """The exit status of a command ended by ``signum`` (128 + its number)."""
    return 128 + int(signum)
