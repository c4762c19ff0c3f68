"""Recording calibration datasets on the rig: poses, and averaged wrenches, into one CSV.

The procedures behind ``dentical record`` (docs/hardware-record.md), independent of the CLI:
they take connected backend objects and callbacks.

* :func:`record_interactive`: a person moves the arm (jogging from the MecaPortal while
  dentical only watches the monitoring port); at each request the arm must come to rest,
  then after ``settle`` seconds ``samples`` wrench records are averaged.
* :func:`record_plan`: dentical moves the arm itself through a joints plan (the file
  ``dentical gravity-plan -o`` writes), taking a pose at each row.

Either way :class:`PoseWriter` rewrites the whole CSV atomically after every pose, so a
Ctrl-C, a robot error or a lost link keeps every pose taken so far. The file is read as it is
by ``dentical tcp`` (pose and joint columns) and ``dentical gravity-fit`` (with the wrench):

``pose, t_s, j1..j6`` (deg), ``x, y, z, alpha, beta, gamma`` (the **flange** pose in the
robot's base frame, mm and deg, mobile XYZ: the robot's own ``GetPose`` taken back through
the TRF and WRF it held, so the robot's kinematics, not dentical's, made it), and with a
sensor ``fx_N .. tz_Nm`` (the raw wrench averaged, no bias removed: ``gravity-fit`` fits the
bias), ``fx_std_N .. tz_std_Nm`` (their standard deviations over the records) and
``samples``. ``t_s`` counts from the start of the recording (``gravity-fit --drift`` uses it).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone

import numpy as np

from dentical.errors import DeviceError, InputError
from dentical.io.units import pose_mecademic_from_si
from dentical.kinematics.api import tool_transform_from_settrf
from dentical.kinematics.robot import SerialRobot
from dentical.kinematics.rotations import pose_from_transform

__all__ = [
    "PoseRecord",
    "PoseWriter",
    "RecordResult",
    "StillSettings",
    "flange_pose",
    "header_lines",
    "read_plan",
    "record_interactive",
    "record_plan",
    "summary",
    "take_pose",
    "wait_still",
]

#: how long the robot's real-time data may pause before a recording calls the link lost (s):
#: recording moves at human pace with no control loop to feed, so a longer lapse than the
#: loop's 0.1 s is a busy PC, not a lost link
RECORD_LINK_TIMEOUT = 1.0

AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
WRENCH_COLUMNS = tuple(f"{a}_{'N' if a[0] == 'f' else 'Nm'}" for a in AXES)
STD_COLUMNS = tuple(f"{a}_std_{'N' if a[0] == 'f' else 'Nm'}" for a in AXES)
POSE_COLUMNS = ("pose", "t_s", "j1", "j2", "j3", "j4", "j5", "j6",
                "x", "y", "z", "alpha", "beta", "gamma")


@dataclass(frozen=True)
class StillSettings:
    """When the arm counts as still, and how a pose's wrench is averaged.

    Attributes
    ----------
    tolerance_deg : float
        Largest joint change over ``window`` that counts as still (deg). The default, 0.01°,
        is ten times a Meca500's repeatability step and far below any jog.
    window : float
        Time over which the joints must stay within ``tolerance_deg`` (s).
    timeout : float
        Longest wait for the arm to come to rest (s).
    settle : float
        Wait after the arm is still, before averaging (s): the handpiece and cable stop
        swinging and the sensor's filter forgets the motion.
    samples : int
        Wrench records averaged per pose (at 1 kHz, 500 = 0.5 s).
    """

    tolerance_deg: float = 0.01
    window: float = 0.1
    timeout: float = 30.0
    settle: float = 1.0
    samples: int = 500


@dataclass(frozen=True)
class PoseRecord:
    """One recorded pose.

    Attributes
    ----------
    index : int
        1-based pose number (the ``pose`` column).
    t : float
        Seconds since the recording started, when the wrench averaging began (s).
    joints_deg : ndarray, shape (6,)
    flange_mm_deg : ndarray, shape (6,)
        The flange in the base frame: x, y, z (mm), α, β, γ (deg, mobile XYZ).
    reading : RobotReading
        What the robot reported (its pose under its TRF and WRF).
    wrench : ndarray, shape (6,) or None
        Mean raw wrench fx, fy, fz (N), tx, ty, tz (N·m); None without a sensor.
    wrench_std : ndarray, shape (6,) or None
        Standard deviation of each axis over the records (N, N·m).
    samples : int
        Records averaged (those with a zero status word).
    lost : int
        Records lost to sequence gaps while averaging.
    """

    index: int
    t: float
    joints_deg: np.ndarray
    flange_mm_deg: np.ndarray
    reading: object
    wrench: np.ndarray | None = None
    wrench_std: np.ndarray | None = None
    samples: int = 0
    lost: int = 0


@dataclass
class RecordResult:
    """What a recording produced.

    Attributes
    ----------
    poses : list of PoseRecord
    duration : float
        Seconds from start to the last pose (s).
    stop_reason : str
        ``"completed"``, ``"finished"`` (the person quit), or the device error's message.
    """

    poses: list[PoseRecord] = field(default_factory=list)
    duration: float = 0.0
    stop_reason: str = "completed"


def flange_pose(reading) -> np.ndarray:
    """The flange pose in the base frame from the robot's pose, TRF and WRF (mm, deg).

    ``GetPose`` is the TRF in the WRF: ``T_wrf_tool``. The flange is
    ``T_base_flange = T_base_wrf · T_wrf_tool · T_flange_tool⁻¹``, with ``T_base_wrf`` and
    ``T_flange_tool`` the ``SetWrf``/``SetTrf`` values.

    Parameters
    ----------
    reading : RobotReading
        ``pose_mm_deg``, ``trf_mm_deg``, ``wrf_mm_deg`` (each shape (6,), mm and deg).

    Returns
    -------
    ndarray, shape (6,)
        x, y, z (mm), α, β, γ (deg, mobile XYZ).
    """
    T_wrf_tool = tool_transform_from_settrf(reading.pose_mm_deg)
    T_base_wrf = tool_transform_from_settrf(reading.wrf_mm_deg)
    T_flange_tool = tool_transform_from_settrf(reading.trf_mm_deg)
    T = T_base_wrf @ T_wrf_tool @ np.linalg.inv(T_flange_tool)
    return pose_mecademic_from_si(pose_from_transform(T))


def read_plan(path: str, robot: SerialRobot) -> np.ndarray:
    """The joints of a plan CSV (``j1..j6``, deg or with a unit suffix), checked against the limits.

    Returns
    -------
    ndarray, shape (K, n)
        Joint targets (deg).

    Raises
    ------
    InputError
        No joint columns, no rows, or a row outside the robot's limits (naming the line, the
        joint and the limits), before anything moves.
    """
    from dentical.io.csvio import read_table

    table = read_table(path, require=("joints",), min_rows=1)
    q = table.joints(robot.n)
    for i in np.flatnonzero(~robot.within_limits(q)):
        j, v, lo, hi = robot.limit_violations(q[i])[0]
        raise InputError(f"{table.where(int(i))}: j{j} = {np.degrees(v):.3f} deg is outside the "
                         f"{robot.name} limits [{np.degrees(lo):.0f}, {np.degrees(hi):.0f}] deg; "
                         "nothing was moved")
    return np.degrees(q)


def wait_still(arm, settings: StillSettings, *, sleep: Callable[[float], None] = time.sleep):
    """Wait until the joints stay within ``tolerance_deg`` for ``window`` s; the last reading.

    Parameters
    ----------
    arm : object with ``snapshot()``
        A :class:`~dentical.backends.meca500.Meca500Arm` or ``Meca500Monitor``.

    Raises
    ------
    DeviceError
        The arm did not come to rest within ``timeout`` (or the robot's own errors).
    """
    deadline = time.monotonic() + settings.timeout
    step = max(settings.window / 5.0, 0.002)
    ref = arm.snapshot()
    since = time.monotonic()
    while True:
        sleep(step)
        now_reading = arm.snapshot()
        if np.max(np.abs(now_reading.joints_deg - ref.joints_deg)) > settings.tolerance_deg:
            ref, since = now_reading, time.monotonic()
        elif time.monotonic() - since >= settings.window:
            return now_reading
        if time.monotonic() > deadline:
            raise DeviceError(f"robot {arm.address}: the arm did not come to rest within "
                              f"{settings.timeout:g} s (joints still changing by more than "
                              f"{settings.tolerance_deg:g} deg)")


def take_pose(arm, sensor, index: int, t0: float, settings: StillSettings, *,
              sleep: Callable[[float], None] = time.sleep) -> PoseRecord:
    """Wait for rest, settle, average the wrench, read the robot again: one :class:`PoseRecord`.

    The robot is read after the averaging too: had the arm moved meanwhile (a jog, a bump)
    the pose is refused rather than paired with a wrench of another orientation.

    Raises
    ------
    DeviceError
        The arm moved during the averaging, the sensor stalled or every record had a fault.
    """
    wait_still(arm, settings, sleep=sleep)
    if settings.settle > 0:
        sleep(settings.settle)
    before = arm.snapshot()
    t = time.monotonic() - t0
    mean = std = None
    n_ok = lost = 0
    if sensor is not None:
        rec = sensor.collect(settings.samples)
        good = rec.wrench[rec.ok]
        if not len(good):
            raise DeviceError(f"{sensor.where}: every record of pose {index} had a non-zero "
                              "status word (saturation or a box fault)")
        mean, std, n_ok, lost = good.mean(axis=0), good.std(axis=0), int(len(good)), int(rec.lost)
    after = arm.snapshot()
    if np.max(np.abs(after.joints_deg - before.joints_deg)) > settings.tolerance_deg:
        raise DeviceError(f"robot {arm.address}: the arm moved while pose {index} was averaged; "
                          "keep it still until the pose is taken")
    return PoseRecord(index, t, after.joints_deg, flange_pose(after), after, mean, std, n_ok, lost)


class PoseWriter:
    """The output CSV, rewritten whole and atomically after every pose.

    Parameters
    ----------
    path : str
        The output file.
    with_wrench : bool
        Write the wrench columns (a sensor was given).
    header : sequence of str
        Comment lines (without ``#``) written above the column names.
    """

    def __init__(self, path: str, with_wrench: bool, header: Sequence[str] = ()) -> None:
        self.path = path
        self.with_wrench = with_wrench
        self.header = list(header)
        self.poses: list[PoseRecord] = []

    @property
    def columns(self) -> tuple[str, ...]:
        extra = WRENCH_COLUMNS + STD_COLUMNS + ("samples",) if self.with_wrench else ()
        return POSE_COLUMNS + extra

    def text(self) -> str:
        """The CSV as it stands: comments, frames, column names, one row per pose."""
        from dentical.io.csvio import format_csv

        rows, fmts = [], ["%d", "%.3f"] + ["%.6f"] * 12
        for p in self.poses:
            row = [p.index, p.t, *p.joints_deg, *p.flange_mm_deg]
            if self.with_wrench:
                row += [*p.wrench, *p.wrench_std, p.samples]
            rows.append(row)
        if self.with_wrench:
            fmts += ["%.6f"] * 3 + ["%.7f"] * 3 + ["%.6f"] * 3 + ["%.7f"] * 3 + ["%d"]
        lines = [f"# {h}" for h in self.header] + [f"# {h}" for h in self._frames()]
        return "\n".join(lines) + "\n" + format_csv(self.columns, rows, fmts, negative_zeros=False)

    def _frames(self) -> list[str]:
        """A comment naming the TRF and WRF the poses were taken under (each distinct one)."""
        seen: list[tuple] = []
        for p in self.poses:
            key = (tuple(np.round(p.reading.trf_mm_deg, 6)), tuple(np.round(p.reading.wrf_mm_deg, 6)))
            if key not in seen:
                seen.append(key)

        def six(v):
            return ",".join(f"{x:g}" for x in v)

        return [f"robot TRF {six(trf)} and WRF {six(wrf)} (mm, deg) held while recording"
                for trf, wrf in seen]

    def add(self, pose: PoseRecord) -> None:
        """Append a pose and rewrite the file (the previous version stays until the rename)."""
        from dentical.io.atomic import write_text_atomic

        self.poses.append(pose)
        write_text_atomic(self.path, self.text())


def header_lines(robot_where: str, sensor_where: str | None, settings: StillSettings,
                 mode: str) -> list[str]:
    """The comment lines that say how a file was recorded and what its columns mean."""
    stamp = datetime.now(timezone.utc).replace(microsecond=0).isoformat()
    lines = [f"dentical record ({mode}), {stamp}, robot {robot_where}"
             + (f", {sensor_where}" if sensor_where else ""),
             "x,y,z,alpha,beta,gamma: the flange in the base frame (mm, deg, mobile XYZ), the "
             "robot's GetPose taken back through its TRF and WRF; j1..j6: its joints (deg)"]
    if sensor_where:
        lines.append(f"fx_N..tz_Nm: raw wrench in the sensor frame (N, N·m, no bias removed), "
                     f"mean of {settings.samples} records after {settings.settle:g} s at rest; "
                     "*_std_*: their standard deviations; t_s: s since the start")
    return lines


def record_interactive(arm, sensor, writer: PoseWriter, ask: Callable[[int], str | None],
                       settings: StillSettings, *,
                       on_pose: Callable[[PoseRecord], None] | None = None,
                       sleep: Callable[[float], None] = time.sleep) -> RecordResult:
    """Take a pose each time ``ask`` returns a line, until it returns ``q`` or None (EOF).

    Parameters
    ----------
    arm : object with ``snapshot()`` and ``address``
        Usually a ``Meca500Monitor``: the person jogs the robot from its own interface.
    sensor : NetFTSensor or None
        Started; None records poses only (a TCP dataset).
    writer : PoseWriter
        Rewritten after each pose.
    ask : callable
        ``k → line`` for pose k (1-based): the command prompts and reads a line of stdin.
    settings : StillSettings

    Returns
    -------
    RecordResult
        ``stop_reason`` ``"finished"``. A device error propagates (the file keeps the poses
        taken before it).
    """
    result = RecordResult(stop_reason="finished")
    t0 = time.monotonic()
    while True:
        line = ask(len(writer.poses) + 1)
        if line is None or line.strip().lower() in ("q", "quit", "exit"):
            break
        pose = take_pose(arm, sensor, len(writer.poses) + 1, t0, settings, sleep=sleep)
        writer.add(pose)
        result.poses.append(pose)
        result.duration = time.monotonic() - t0
        if on_pose is not None:
            on_pose(pose)
    return result


def record_plan(arm, sensor, plan_deg: np.ndarray, writer: PoseWriter, settings: StillSettings, *,
                move_timeout: float = 60.0, joint_vel_percent: float | None = None,
                on_pose: Callable[[PoseRecord], None] | None = None,
                sleep: Callable[[float], None] = time.sleep) -> RecordResult:
    """Move to each row of ``plan_deg`` (``MoveJoints``), wait for rest, settle, take the pose.

    Parameters
    ----------
    arm : Meca500Arm
        Connected with control, activated and homed (``move_joints`` and ``snapshot``).
    sensor : NetFTSensor or None
    plan_deg : ndarray, shape (K, 6)
        Joint targets (deg), checked against the limits already (:func:`read_plan`).
    writer : PoseWriter
    settings : StillSettings
    move_timeout : float
        Longest wait for one move (s).
    joint_vel_percent : float, optional
        ``SetJointVel`` (percent of the speed limits) before the first move.

    Returns
    -------
    RecordResult
        ``stop_reason`` ``"completed"``, or the one-line message of the robot or sensor error
        that ended it; the poses before it are in ``poses`` and in the file.
    """
    result = RecordResult()
    t0 = time.monotonic()
    try:
        for k, q in enumerate(np.asarray(plan_deg, dtype=float), start=1):
            arm.move_joints(q, timeout=move_timeout,
                            joint_vel_percent=joint_vel_percent if k == 1 else None)
            pose = take_pose(arm, sensor, k, t0, settings, sleep=sleep)
            writer.add(pose)
            result.poses.append(pose)
            result.duration = time.monotonic() - t0
            if on_pose is not None:
                on_pose(pose)
    except DeviceError as exc:
        result.stop_reason = str(exc)
    return result


def summary(result: RecordResult, path: str, with_wrench: bool) -> dict:
    """The ``record --json`` document: poses, file, per-pose wrench std, duration."""
    poses = []
    for p in result.poses:
        d = {"pose": p.index, "t_s": p.t, "joints": p.joints_deg.tolist(),
             "flange": p.flange_mm_deg.tolist()}
        if with_wrench:
            d["wrench"] = dict(zip(AXES, p.wrench.tolist()))
            d["std"] = dict(zip(AXES, p.wrench_std.tolist()))
            d["samples"] = p.samples
            d["lost"] = p.lost
        poses.append(d)
    return {
        "file": path,
        "poses": len(result.poses),
        "duration_s": result.duration,
        "stop_reason": result.stop_reason,
        "records": poses,
        "units": {"joints": "deg", "flange": "mm, deg (mobile XYZ), base frame",
                  "wrench": "N, N·m (sensor frame, raw)", "t_s": "s"},
    }
