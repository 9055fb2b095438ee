"""SIGTERM and SIGHUP stop a command the way Ctrl-C does.

Python's default for SIGTERM (``kill PID``, a batch scheduler's time limit, ``docker stop``)
and SIGHUP (a closed terminal) is to die on the spot: no ``finally`` runs, so the temp file
being written stays on disk.  :func:`terminate_as_interrupt` turns either signal into a
:class:`Terminated` (a ``KeyboardInterrupt``) raised in the main thread, so the same cleanup
paths run as for Ctrl-C (:func:`geoillum.io.atomic.atomic_path` removes its temp file, the
GIS exports remove theirs, a local dask cluster is closed) and the CLI exits with
``128 + signal number`` (143 for SIGTERM, 129 for SIGHUP; Ctrl-C stays 130).

A signal the process inherited as ignored stays ignored, as Python leaves an ignored SIGINT
alone: ``nohup geoillum run …`` keeps running when its terminal closes (SIGHUP), and a job
started in the background by a script (``&``: SIGINT ignored) is not stopped by Ctrl-C.

A repeat of a signal within :data:`GRACE_S` seconds is ignored, so that it cannot cut that
cleanup short (it takes well under a second); a later one raises again, and SIGKILL still
stops the process at once.
"""
from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator

__all__ = ["Terminated", "terminate_as_interrupt", "exit_code"]

#: the signals that stop a command like Ctrl-C (those this platform has)
SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))

#: seconds after a stop signal during which a repeat is ignored (the cleanup runs)
GRACE_S = 5.0


class Terminated(KeyboardInterrupt):
    """The process got a stop signal (SIGTERM, SIGHUP): unwinds like Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


def exit_code(exc: KeyboardInterrupt) -> int:
    """Shell convention: 128 + the signal number (SIGINT 130, SIGTERM 143, SIGHUP 129)."""
    return 128 + (exc.signum if isinstance(exc, Terminated) else int(signal.SIGINT))


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """While inside, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread.

    The previous handlers are restored on exit (``main()`` runs in-process in the tests).
    Outside the main thread (where Python cannot set handlers) this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raised = []

    def handler(signum, frame):
        if raised and time.monotonic() - raised[-1] < GRACE_S:  # the cleanup is running: let it finish
            return
        raised.append(time.monotonic())
        raise Terminated(signum)

    previous = {}
    try:
        for s in SIGNALS:
            if signal.getsignal(s) == signal.SIG_IGN:  # ignored by who started us (``nohup``): keep it so
                continue
            previous[s] = signal.signal(s, handler)
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
