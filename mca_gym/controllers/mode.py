"""The controller modes of the MCA: one enum for the whole project."""

from __future__ import annotations

from enum import IntEnum


class Mode(IntEnum):
    """Which MCA controller acts (DESIGN sections 3 and 4).

    The values are the supervisor task's actions (``Discrete(3)``); ``UNKNOWN`` marks a step of
    a policy that has no controller modes (PPO's flat policy, random, DWA, ...).
    """

    UNKNOWN = -1
    ATTRACTION = 0
    AVOID_CW = 1
    AVOID_CCW = 2

    @property
    def label(self) -> str:
        """Short name used in tables, figures and frames."""
        return _LABELS[self]

    @property
    def is_avoidance(self) -> bool:
        """Whether this mode turns around an obstacle."""
        return self in (Mode.AVOID_CW, Mode.AVOID_CCW)


_LABELS = {
    Mode.UNKNOWN: "unknown",
    Mode.ATTRACTION: "attraction",
    Mode.AVOID_CW: "avoid-cw",
    Mode.AVOID_CCW: "avoid-ccw",
}
