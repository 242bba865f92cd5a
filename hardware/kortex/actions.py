"""Following a move while it runs: our action on the action topic (`ActionTracker`) and the measured angles
against the planned range (`Track`)."""

from __future__ import annotations

import logging
import threading

import numpy as np

from armear_jax.grids import wrap_degrees
from hardware.kortex.errors import enum_name

__all__ = ["ActionTracker", "Track"]

# Kinova's enum values (kortex api_python/doc/markdown/enums), used where the module lacks the names.
ACTION_END, ACTION_ABORT, ACTION_START = 1, 2, 4  # Base.ActionEvent
ACTION_PREPROCESS_START, ACTION_PREPROCESS_ABORT = 5, 6

log = logging.getLogger(__name__)


class ActionTracker:
    """Our action, followed on the action topic (which carries every session's notifications).

    The first ACTION_START of `action_type` after `arm()` is ours; then only that action's END or ABORT
    counts. Another ACTION_START meanwhile means another action took over (outcome "foreign"). An ABORT
    or PREPROCESS_ABORT of `action_type` before any START is taken as ours refused. ACTION_STARTs of
    `action_type` are counted whatever the outcome, so that a Stop can be repeated for one that comes
    after it; `preprocessing()` says whether one of that type is still being preprocessed."""

    def __init__(self, pb, action_type: int):
        self.START, self.END = getattr(pb, "ACTION_START", ACTION_START), getattr(pb, "ACTION_END", ACTION_END)
        self.ABORT = getattr(pb, "ACTION_ABORT", ACTION_ABORT)
        self.PRE_START = getattr(pb, "ACTION_PREPROCESS_START", ACTION_PREPROCESS_START)
        self.PRE_ABORT = getattr(pb, "ACTION_PREPROCESS_ABORT", ACTION_PREPROCESS_ABORT)
        self.kind, self._types = int(action_type), getattr(pb, "ActionType", None)
        self.done = threading.Event()
        self._changed = threading.Condition()
        self.armed = self.may_start = False
        self.ours: tuple[int, int] | None = None
        self.outcome: str | None = None
        self.detail = ""
        self.notification = None
        self.starts = self.ignored = 0
        self._preprocessing: set[int] = set()

    def arm(self) -> None:
        with self._changed:
            self.armed = self.may_start = True

    def refused(self) -> None:
        """The arm refused the call: no action of ours will start."""
        with self._changed:
            self.may_start = False

    def starts_seen(self) -> int:
        with self._changed:
            return self.starts

    def wait_for_start(self, seen: int, timeout: float) -> bool:
        """Whether more than `seen` ACTION_STARTs of our type have come, waiting up to `timeout` s."""
        with self._changed:
            return self._changed.wait_for(lambda: self.starts > seen, timeout)

    def preprocessing(self) -> bool:
        with self._changed:
            return bool(self._preprocessing)

    def unseen(self) -> str:
        """For a timeout message: that our ACTION_START never came, if so."""
        if self.ours is not None:
            return ""
        return (f"; no ACTION_START of a {enum_name(self._types, self.kind, {})} action came, {self.ignored} "
                "other notifications did")

    def finish(self, outcome: str, detail: str = "", notification=None) -> None:
        with self._changed:
            self._finish(outcome, detail, notification)

    def _finish(self, outcome, detail, notification):
        if self.outcome is None:
            self.outcome, self.detail, self.notification = outcome, detail, notification
            self.done.set()

    def __call__(self, notification) -> None:
        event, handle = notification.action_event, notification.handle
        key = (int(handle.identifier), int(handle.action_type))
        with self._changed:
            if not self.armed:
                self.ignored += 1
            elif event == self.START:
                self._on_start(key, notification)
            elif event == self.PRE_START and key[1] == self.kind:
                self._preprocessing.add(key[0])
            elif event in (self.END, self.ABORT, self.PRE_ABORT):
                self._on_end(event, key, notification)
            else:
                self.ignored += 1

    def _on_start(self, key, notification):
        self._preprocessing.discard(key[0])
        if key[1] == self.kind:
            self.starts += 1
            self._changed.notify_all()
        if self.outcome is not None or key == self.ours:
            return
        if self.ours is None and key[1] == self.kind:
            self.ours = key
            return
        kind = enum_name(self._types, key[1], {})
        self._finish("foreign", f"another action ({kind} #{key[0]}) started during our move (Web App, joystick or "
                                "another program?)", notification)

    def _on_end(self, event, key, notification):
        if key[1] == self.kind:
            self._preprocessing.discard(key[0])
        if self.outcome is None and key == self.ours and event != self.PRE_ABORT:
            self._finish("end" if event == self.END else "abort", "", notification)
        elif self.outcome is None and self.ours is None and key[1] == self.kind and event != self.END:
            self._finish("abort", "", notification)  # refused before it started
        else:
            self.ignored += 1
            log.debug("ignored a notification of another action: event %s, action %s", event, key)


class Track:
    """Each joint's change since the start, unwrapped reading by reading, kept within the planned range
    ``[min(0, Δ), max(0, Δ)]`` ± tolerance (degrees ``[7]``)."""

    def __init__(self, start_deg, delta_deg, tolerance_deg: float):
        self.previous, self.delta = np.asarray(start_deg, float), np.asarray(delta_deg, float)
        self.moved = np.zeros(len(self.delta))
        self.low = np.minimum(0.0, self.delta) - tolerance_deg
        self.high = np.maximum(0.0, self.delta) + tolerance_deg
        self.tolerance = tolerance_deg

    def update(self, measured_deg) -> str | None:
        """Take one reading ``[7]``; what is wrong (None while every joint stays within its range)."""
        measured = np.asarray(measured_deg, float)
        self.moved = self.moved + wrap_degrees(measured - self.previous)
        self.previous = measured
        bad = np.flatnonzero((self.moved < self.low) | (self.moved > self.high))
        if bad.size == 0:
            return None
        j = int(bad[0])
        return (f"joint {j + 1} turned {self.moved[j]:+.1f} deg where the plan turns it {self.delta[j]:+.1f} deg "
                f"(tolerance {self.tolerance} deg): the arm is not following the planned path")
