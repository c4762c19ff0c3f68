"""A fake rig: the fake Meca500 and a fake Net F/T box whose wrench follows the fake arm.

The Net F/T fake reads the handpiece's weight at the fake arm's current joints (the payload
model of docs/gravity.md, with the sensor mounted on the flange), plus an optional push of the
operator's hand as a function of time, so a ``dentical run`` against it sees what the rig
would show: the weight turning with the tool, the bias, noise, and the hand. For the tests of
``dentical run --robot --ft``, the bench's loop-rate figures, and rehearsal::

    python -m dentical.backends.fakes.rig      # prints the --robot and --ft addresses
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence

import numpy as np

from dentical.backends.fakes.meca500 import FakeMeca500
from dentical.backends.fakes.netft import FakeNetFT
from dentical.kinematics.payload import GravityParams, gravity_wrench
from dentical.kinematics.pinocchio_model import PinocchioKinematics
from dentical.kinematics.robot import SerialRobot, meca500_r3
from dentical.sim.sensor import HANDPIECE

__all__ = ["FakeRig", "START_DEG"]

#: where the fake arm starts (deg): the simulator's start pose, flange pointing down
START_DEG = (0.0, 10.0, 10.0, 0.0, 70.0, 0.0)


class FakeRig:
    """The fake Meca500 and a coupled fake Net F/T, started together.

    Parameters
    ----------
    payload : GravityParams
        What the sensor carries (the sample handpiece by default); the profile the run uses
        should say the same.
    push : callable, optional
        ``t → (fx, fy, fz, tx, ty, tz)`` added in the sensor frame (N, N·m), t in s since start.
    noise : float
        Force noise per record (N); the torque noise is a fiftieth of it (N·m).
    robot : SerialRobot, optional
    """

    def __init__(self, payload: GravityParams = HANDPIECE,
                 push: Callable[[float], Sequence[float]] | None = None, noise: float = 0.002,
                 robot: SerialRobot | None = None, rate_hz: float = 1000.0, seed: int = 0):
        self.robot = robot if robot is not None else meca500_r3()
        self.payload = payload
        self.push = push
        self.arm = FakeMeca500(self.robot, q0_deg=START_DEG)
        self._kin = PinocchioKinematics(self.robot)
        self._q_last: tuple | None = None
        self._w_last = np.zeros(6)
        self.ft = FakeNetFT(self._wrench, rate_hz=rate_hz, noise=(noise,) * 3 + (noise / 50,) * 3,
                            seed=seed)
        self._stack = contextlib.ExitStack()

    def _wrench(self, t: float) -> Sequence[float]:
        q = tuple(self.arm.joints_deg.tolist())
        if q != self._q_last:  # the arm moves every 2 ms, the box sends every 1 ms
            R_BS = self._kin.fk(np.radians(q), "flange")[:3, :3]
            self._q_last, self._w_last = q, gravity_wrench(R_BS, self.payload)
        w = self._w_last
        if self.push is not None:
            w = w + np.asarray(self.push(t), dtype=float)
        return w.tolist()

    def start(self) -> FakeRig:
        # the fakes are context managers that start on entry: start() here as well would start
        # each twice (two server threads on one fake)
        import sys

        # the fakes' threads (1 kHz records, 1 kHz robot data) must not wait the interpreter's
        # default 5 ms for its lock: a box or a robot is hardware, and never that late
        before = sys.getswitchinterval()
        sys.setswitchinterval(2e-4)
        self._stack.callback(sys.setswitchinterval, before)
        self._stack.enter_context(self.arm)
        self._stack.enter_context(self.ft)
        return self

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> FakeRig:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def run_options(self) -> list[str]:
        """The ``dentical run`` options that reach this rig."""
        return ["--robot", self.arm.address, "--ft", self.ft.address,
                "--ft-http-port", str(self.ft.http_port)]


if __name__ == "__main__":  # pragma: no cover - a person's rehearsal
    from dentical.backends.fakes import wait_for_ctrl_c

    with FakeRig() as rig:
        print("fake rig running; Ctrl-C stops it")
        print("  dentical run " + " ".join(rig.run_options()) + " --spindle sim --profile P ...")
        print(f"  dentical robot check --robot {rig.arm.address}")
        wait_for_ctrl_c()
