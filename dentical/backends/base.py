"""One small interface per device kind: the arm, the force sensor, the spindle and the clock.

The runtime loop talks only to these protocols, so the simulated rig (:mod:`.sim`) and the real
devices (the Meca500, the Net F/T box, the CANopen spindle drive) are interchangeable. Everything
crossing them is SI (rad, rad/s, N, N·m, A, rpm for the spindle's speed as the drives count it,
s); a backend converts to its device's units inside itself and nowhere else
(docs/devices.md). The readings are named tuples: immutable, and made every tick at a third
of a frozen dataclass's cost.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from dentical.kinematics.robot import SerialRobot

__all__ = [
    "ArmBackend",
    "ArmState",
    "Clock",
    "ForceSensorBackend",
    "SpindleBackend",
    "SpindleState",
    "WrenchSample",
]


class ArmState(NamedTuple):
    """The arm as read at one tick.

    Attributes
    ----------
    t : float
        Time of the reading (s, the backend's clock).
    q : ndarray, shape (n,)
        Joint angles (rad), as the robot reports them.
    qdot : ndarray, shape (n,)
        Joint velocities (rad/s).
    error : str or None
        The robot's error, if it is in error (or its link is lost).
    """

    t: float
    q: np.ndarray
    qdot: np.ndarray
    error: str | None = None


class WrenchSample(NamedTuple):
    """One force/torque sample in the sensor frame S.

    Attributes
    ----------
    t : float
        Time the sample was taken (s, the backend's clock).
    wrench : tuple of 6 float
        ``fx, fy, fz`` (N), ``tx, ty, tz`` (N·m), about S's origin in S axes.
    ok : bool
        The sensor's own status (False: a non-zero Net F/T status word).
    sequence : int
        The device's sample counter, for gap detection.
    fault : str or None
        What is wrong when ``ok`` is False, in one line naming the sensor (a status word, a
        sequence gap); None lets the supervisor say "the sensor reports a fault".
    """

    t: float
    wrench: tuple[float, float, float, float, float, float]
    ok: bool = True
    sequence: int = 0
    fault: str | None = None


class SpindleState(NamedTuple):
    """The spindle drive as read at one tick.

    Attributes
    ----------
    rpm : float
        Actual speed (rev/min; positive is clockwise, cutting).
    current : float
        Motor current (A).
    fault : str or None
        The drive's fault, if any.
    """

    rpm: float
    current: float
    fault: str | None = None


@runtime_checkable
class Clock(Protocol):
    """Time for the loop: the wall clock on the rig, simulated time in simulation."""

    def now(self) -> float:
        """Current time (s)."""

    def sleep_until(self, t: float) -> None:
        """Return at time ``t`` (s) or as soon after as possible."""


@runtime_checkable
class ArmBackend(Protocol):
    """A robot arm driven by joint velocities (the Meca500's ``MoveJointsVel``)."""

    robot: SerialRobot

    def read(self) -> ArmState:
        """The latest joint state."""

    def command_velocity(self, qdot: np.ndarray) -> None:
        """Joint velocities (rad/s), held until the next command or the velocity timeout."""

    def stop(self) -> None:
        """Stop now: zero velocity (and clear queued motion)."""


@runtime_checkable
class ForceSensorBackend(Protocol):
    """A six-axis force/torque sensor."""

    def read(self) -> WrenchSample | None:
        """The latest sample, or None when none has arrived."""


@runtime_checkable
class SpindleBackend(Protocol):
    """The handpiece motor's drive: a speed command and the measured current."""

    def command_rpm(self, rpm: float) -> None:
        """Target speed (rev/min; negative reverses)."""

    def read(self) -> SpindleState:
        """Actual speed and current."""

    def stop(self) -> None:
        """Stop the motor."""
