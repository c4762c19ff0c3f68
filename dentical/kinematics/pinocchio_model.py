"""Pinocchio models of a :class:`SerialRobot`, and a fast single-configuration FK + Jacobian.

Each joint becomes a revolute-z joint (``JointModelRZ``) placed at the robot's fixed
transform, so Pinocchio's configuration is θ = q + offsets (the DH angles), while every
function here takes q, the robot's own joint readings. Two operational frames are added:
``flange`` (FRF) and ``tool`` (TRF = FRF·T_flange_tool).

Jacobian frames (docs/kinematics.md#jacobians):

* ``"base"``   = thesis Jg0 = Pinocchio ``LOCAL_WORLD_ALIGNED``;
* ``"flange"`` / ``"tool"`` = thesis Jg6 (at that frame) = Pinocchio ``LOCAL``;
* ``"world"``  = Pinocchio ``WORLD``: linear part is Jg0's plus p × ω (not a thesis Jacobian).

Pinocchio is imported here at module level: import this module lazily from CLI code.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from dentical.kinematics.robot import SerialRobot

_REF = {
    "base": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    "flange": pin.ReferenceFrame.LOCAL,
    "tool": pin.ReferenceFrame.LOCAL,
    "world": pin.ReferenceFrame.WORLD,
}


def _se3(T: np.ndarray) -> pin.SE3:
    T = np.asarray(T, dtype=float)
    return pin.SE3(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


def _finite_or(x: np.ndarray, big: float) -> np.ndarray:
    # Pinocchio stores limits as plain doubles; a large finite value stands for "none"
    return np.where(np.isfinite(x), x, big)


def build_pinocchio_model(
    robot: SerialRobot, T_flange_tool: np.ndarray | None = None
) -> tuple[pin.Model, pin.Data]:
    """A Pinocchio model with frames ``flange`` and ``tool``.

    Parameters
    ----------
    robot : SerialRobot
    T_flange_tool : array_like, shape (4, 4), optional
        TRF in the FRF (m); identity if omitted (``tool`` then coincides with ``flange``).

    Returns
    -------
    model, data
        Configuration θ = q + robot.offsets (rad); joint limits and velocity limits are
        those of the robot shifted by the offsets (±1e10 where unbounded). Inertias are
        zero: the model is for kinematics only.
    """
    model = pin.Model()
    model.name = robot.name
    parent = 0
    for i in range(robot.n):
        parent = model.addJoint(parent, pin.JointModelRZ(), _se3(robot.fixed[i]), f"joint{i + 1}")
        model.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
    fl = model.addFrame(
        pin.Frame("flange", parent, 0, _se3(robot.T_last_flange), pin.FrameType.OP_FRAME)
    )
    T_last_tool = robot.T_last_flange @ (np.eye(4) if T_flange_tool is None else np.asarray(T_flange_tool))
    model.addFrame(pin.Frame("tool", parent, fl, _se3(T_last_tool), pin.FrameType.OP_FRAME))
    model.lowerPositionLimit = _finite_or(robot.lower + robot.offsets, -1e10)
    model.upperPositionLimit = _finite_or(robot.upper + robot.offsets, 1e10)
    model.velocityLimit = _finite_or(robot.vmax, 1e10)
    return model, model.createData()


class PinocchioKinematics:
    """FK and Jacobians of one robot + tool through Pinocchio.

    :meth:`fk_jacobian` is the fast path for a control loop (one configuration,
    ≈ 2 µs from Python on the development machine); :meth:`batch` loops over many
    configurations for cross-checks. One instance holds one ``pin.Data`` workspace, so it is
    not thread-safe: give each thread its own instance.

    Parameters
    ----------
    robot : SerialRobot
    T_flange_tool : array_like, shape (4, 4), optional
        TRF in the FRF (m).
    """

    def __init__(self, robot: SerialRobot, T_flange_tool: np.ndarray | None = None) -> None:
        self.robot = robot
        self.model, self.data = build_pinocchio_model(robot, T_flange_tool)
        self.frame_ids = {
            "flange": self.model.getFrameId("flange"),
            "tool": self.model.getFrameId("tool"),
        }
        self._offsets = np.array(robot.offsets, dtype=float)
        self._theta = np.zeros(robot.n)

    def theta(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration θ = q + offsets (rad), shape (..., n)."""
        return np.asarray(q, dtype=float) + self._offsets

    def fk_jacobian(
        self, q: np.ndarray, frame: str = "tool", reference: str | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """End-frame pose and geometric Jacobian for one configuration.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles (rad), the robot's own readings.
        frame : {"tool", "flange"}
            Which end frame.
        reference : {None, "base", "flange", "tool", "world"}
            Axes of the Jacobian; None means the end frame's own axes (Pinocchio LOCAL).

        Returns
        -------
        T : ndarray, shape (4, 4)
            End frame in the base frame (m).
        J : ndarray, shape (6, n)
            Rows ``[v; ω]``; linear rows in m/rad.
        """
        fid = self.frame_ids[frame]
        np.add(q, self._offsets, out=self._theta)
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, self._theta)  # also runs forward kinematics
        M = pin.updateFramePlacement(model, data, fid)
        J = pin.getFrameJacobian(model, data, fid, _REF[reference or frame])
        return M.homogeneous, J.reshape(6, -1)  # Pinocchio gives a (6,) vector for one joint

    def fk(self, q: np.ndarray, frame: str = "tool") -> np.ndarray:
        """End-frame pose only (no Jacobian: cheaper, for a simulation's plant), (4, 4) in m."""
        fid = self.frame_ids[frame]
        np.add(q, self._offsets, out=self._theta)
        pin.forwardKinematics(self.model, self.data, self._theta)
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous

    def batch(
        self, q: np.ndarray, frame: str = "tool", reference: str | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fk_jacobian` over ``q`` of shape (N, n) → T (N, 4, 4), J (N, 6, n)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.robot.n)
        T = np.empty((len(q), 4, 4))
        J = np.empty((len(q), 6, self.robot.n))
        for k in range(len(q)):
            T[k], J[k] = self.fk_jacobian(q[k], frame, reference)
        return T, J
