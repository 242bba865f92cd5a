"""Signals while a Kortex session is open: SIGTERM and SIGHUP raise `SignalInterrupt` (a KeyboardInterrupt,
as Ctrl-C is), so every way out unwinds through ``with``; `signals_held` defers all three while a Stop or a
close must finish. Handlers are only touched from the main thread (Python allows no other)."""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["SignalInterrupt", "signals_held", "raise_on_exit_signals", "restore"]

HELD_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
EXIT_SIGNALS = tuple(s for s in HELD_SIGNALS if s != signal.SIGINT)


class SignalInterrupt(KeyboardInterrupt):
    """SIGTERM or SIGHUP while connected (Ctrl-C stays a plain KeyboardInterrupt); `signum` says which."""

    def __init__(self, signum: int):
        super().__init__(f"{signal.Signals(signum).name} received")
        self.signum = int(signum)


def _raise_signal(signum, frame):
    raise SignalInterrupt(signum)


def in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def raise_on_exit_signals() -> dict:
    """Make SIGTERM and SIGHUP raise `SignalInterrupt`; the previous handlers, for `restore` (empty off the
    main thread)."""
    if not in_main_thread():
        return {}
    return {signum: signal.signal(signum, _raise_signal) for signum in EXIT_SIGNALS}


def restore(handlers: dict) -> None:
    """Give each signal in `handlers` its handler back (SIG_DFL where it had none from Python)."""
    for signum, handler in handlers.items():
        signal.signal(signum, signal.SIG_DFL if handler is None else handler)


@contextlib.contextmanager
def signals_held():
    """Hold SIGINT, SIGTERM and SIGHUP while the block runs (a Stop and a close must finish: a second Ctrl-C
    must not break them); yields the list of the signals that came meanwhile."""
    caught: list[int] = []
    previous = {}
    if in_main_thread():
        for signum in HELD_SIGNALS:
            previous[signum] = signal.signal(signum, lambda number, frame: caught.append(number))
    try:
        yield caught
    finally:
        restore(previous)
