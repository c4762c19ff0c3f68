"""``dentical record``: record the pose (and wrench) datasets that ``tcp`` and ``gravity-fit`` read."""

from __future__ import annotations

import sys

import click

from dentical.commands._common import (
    check_outputs,
    console,
    deliver,
    fmt,
    json_option,
    make_table,
    robot_model_option,
    warn,
)


@click.command("record")
@click.option("--robot", "address", required=True, metavar="HOST[:PORT]",
              help="The Meca500 (control port default 10000).")
@click.option("--monitor-port", type=click.IntRange(1, 65535), default=10001, show_default=True,
              metavar="PORT", help="Without --plan: the robot's monitoring port, read while you "
                                   "jog it from its own interface.")
@click.option("--ft", "ft", default=None, metavar="HOST[:RDT_PORT]",
              help="The Net F/T box (RDT port default 49152): also average the wrench per pose.")
@click.option("--ft-http-port", type=click.IntRange(1, 65535), default=80, show_default=True,
              metavar="PORT", help="Port of the box's web server (netftapi2.xml).")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), metavar="FILE.csv",
              help="The dataset (CSV), rewritten atomically after every pose.")
@click.option("--plan", "plan_path", type=click.Path(dir_okay=False, exists=True), default=None,
              metavar="PLAN.csv", help="Joints (j1..j6, deg) to move to, one pose each, as "
                                       "'dentical gravity-plan -o' writes them.")
@click.option("--samples", type=click.IntRange(2, 10**6), default=500, show_default=True,
              metavar="N", help="Wrench records averaged per pose (500 = 0.5 s at 1 kHz).")
@click.option("--settle", type=click.FloatRange(0.0, 60.0), default=1.0, show_default=True,
              metavar="S", help="Wait once the arm is still, before averaging (s).")
@click.option("--joint-vel", type=click.FloatRange(0.001, 100.0), default=25.0, show_default=True,
              metavar="PCT", help="With --plan: SetJointVel, percent of the joint speed limits.")
@click.option("--move-timeout", type=click.FloatRange(1.0, 600.0), default=60.0, show_default=True,
              metavar="S", help="With --plan: longest wait for one move (s).")
@click.option("--still-timeout", type=click.FloatRange(0.1, 3600.0), default=30.0,
              show_default=True, metavar="S", help="Longest wait for the arm to come to rest (s).")
@click.option("--yes", is_flag=True, help="With --plan: do not ask before the arm moves.")
@robot_model_option
@json_option
def record(address, monitor_port, ft, ft_http_port, output, plan_path, samples, settle, joint_vel,
           move_timeout, still_timeout, yes, robot_model, as_json):
    """Record poses (and averaged wrenches) into FILE.csv for 'tcp' and 'gravity-fit'.

    Interactively (no --plan): dentical only watches the robot's monitoring port; jog it
    from the MecaPortal, and press Enter to take each pose (q, or end of input, finishes).
    With --plan: dentical takes control, activates and homes the robot (after asking, unless
    --yes), moves to each row with MoveJoints and takes a pose there.

    A pose is taken once the joints are still (0.01 deg over 0.1 s), after --settle s, the
    wrench averaged over --samples records. FILE.csv has pose, t_s, j1..j6 (deg), the flange
    pose x..gamma (mm, deg, base frame) and with --ft the raw wrench fx_N..tz_Nm with its
    standard deviations: 'dentical tcp FILE.csv' and 'dentical gravity-fit FILE.csv' read it
    as it is. The file is rewritten after every pose, so a Ctrl-C or a robot error keeps the
    poses taken (that ends with exit 3). docs/hardware-record.md

    \b
    Examples:
      dentical record --robot 192.168.0.100 -o touches.csv
      dentical gravity-plan -k 16 -o plan.csv
      dentical record --robot 192.168.0.100 --ft 192.168.1.1 --plan plan.csv -o static.csv
    """
    if output == "-":
        from dentical.errors import InputError

        raise InputError("-o -: record writes a file, rewritten after every pose; give a file name")
    check_outputs({"-o": output}, inputs=[plan_path, robot_model])
    from dentical.errors import DenticalError, DeviceError
    from dentical.kinematics.model_files import load_robot_model
    from dentical.runtime import record as R

    robot = load_robot_model(robot_model)
    plan = R.read_plan(plan_path, robot) if plan_path else None  # refused before connecting
    settings = R.StillSettings(timeout=still_timeout, settle=settle, samples=samples)
    with _devices(address, monitor_port, ft, ft_http_port, robot, plan, yes) as (arm, sensor):
        header = R.header_lines(arm.address, sensor.where if sensor else None, settings,
                                f"plan {plan_path}, {len(plan)} rows" if plan is not None
                                else "interactive")
        writer = R.PoseWriter(output, sensor is not None, header)
        if plan is None:
            try:
                result = R.record_interactive(arm, sensor, writer, _ask, settings,
                                              on_pose=_echo_pose)
            except DeviceError as exc:
                raise DeviceError(f"{exc}; {_saved(writer, output)}") from None
        else:
            with _progress(len(plan)) as advance:
                result = R.record_plan(arm, sensor, plan, writer, settings,
                                       move_timeout=move_timeout, joint_vel_percent=joint_vel,
                                       on_pose=advance)
    if result.stop_reason not in ("completed", "finished"):
        raise DeviceError(f"{result.stop_reason}; {_saved(writer, output)}")
    if not result.poses:
        raise DenticalError(f"no pose was taken: {output} was not written")
    doc = R.summary(result, output, sensor is not None)
    lost = sum(p["lost"] for p in doc["records"]) if sensor is not None else 0
    if lost:
        warn(f"{lost} wrench records lost to sequence gaps while averaging (UDP drops)")
    deliver(None, as_json, doc, lambda: _render(doc, sensor is not None))


def _saved(writer, output: str) -> str:
    n = len(writer.poses)
    return f"{n} pose{'s' if n != 1 else ''} saved in {output}" if n else "no pose saved"


def _ask(k: int) -> str | None:
    """Prompt on stderr, read one line of stdin; None at the end of input."""
    click.echo(f"move the robot, press Enter to take pose {k} (q to finish)", err=True)
    line = sys.stdin.readline()
    return None if line == "" else line


def _echo_pose(p) -> None:
    text = f"pose {p.index}: joints {', '.join(f'{v:.3f}' for v in p.joints_deg)} deg"
    if p.wrench is not None:
        text += (f"; f = {', '.join(f'{v:.3f}' for v in p.wrench[:3])} N, std "
                 f"{max(p.wrench_std[:3]) * 1e3:.1f} mN")
    click.echo(text, err=True)


class _devices:
    """Connect the sensor, then the robot (monitoring, or control after the confirmation)."""

    def __init__(self, address, monitor_port, ft, ft_http_port, robot, plan, yes):
        self.args = (address, monitor_port, ft, ft_http_port, robot, plan, yes)
        self._stack = None

    def __enter__(self):
        import contextlib

        from dentical.backends.meca500 import Meca500Arm
        from dentical.backends.netft import NetFTSensor, parse_address

        address, monitor_port, ft, ft_http_port, robot, plan, yes = self.args
        stack = self._stack = contextlib.ExitStack()
        try:
            sensor = None
            if ft is not None:
                host, rdt_port = parse_address(ft)
                sensor = stack.enter_context(NetFTSensor(host, rdt_port, ft_http_port))
            if plan is None:
                arm = stack.enter_context(Meca500Arm.monitor(address, robot, port=monitor_port))
            else:
                if not yes:
                    # activation and homing move the joints too: ask before connecting
                    click.confirm(f"The robot at {address} will be activated, homed and moved "
                                  f"through {len(plan)} poses. Keep a hand on the e-stop. Start?",
                                  abort=True, err=True)
                # recording moves at human pace, with no control loop to feed: a lapse of the
                # real-time data up to RECORD_LINK_TIMEOUT is a busy PC, not a lost link
                from dentical.runtime.record import RECORD_LINK_TIMEOUT

                arm = stack.enter_context(Meca500Arm.connect(address, robot,
                                                             link_timeout=RECORD_LINK_TIMEOUT))
        except BaseException:
            stack.close()
            raise
        return arm, sensor

    def __exit__(self, *exc):
        self._stack.close()


class _progress:
    """A progress bar on stderr (the JSON or the table keep stdout); ``advance(pose)`` per pose."""

    def __init__(self, total: int):
        self.total = total

    def __enter__(self):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

        self._p = Progress("[progress.description]{task.description}", BarColumn(),
                           MofNCompleteColumn(), TimeElapsedColumn(),
                           console=Console(stderr=True), transient=False)
        self._p.start()
        self._task = self._p.add_task("poses", total=self.total)
        return lambda pose: self._p.advance(self._task)

    def __exit__(self, *exc):
        self._p.stop()


def _render(doc: dict, with_wrench: bool) -> None:
    cols = ["pose", "t [s]", "x [mm]", "y [mm]", "z [mm]", "α [deg]", "β [deg]", "γ [deg]"]
    if with_wrench:
        cols += ["fx [N]", "fy [N]", "fz [N]", "σf max [mN]", "στ max [mN·m]"]
    rows = []
    for p in doc["records"]:
        row = [p["pose"], fmt(p["t_s"], 2), *(fmt(v, 3) for v in p["flange"])]
        if with_wrench:
            w, s = p["wrench"], p["std"]
            row += [fmt(w["fx"], 4), fmt(w["fy"], 4), fmt(w["fz"], 4),
                    fmt(max(s["fx"], s["fy"], s["fz"]) * 1e3, 2),
                    fmt(max(s["tx"], s["ty"], s["tz"]) * 1e3, 3)]
        rows.append(row)
    title = (f"{doc['poses']} poses recorded into {doc['file']} in {fmt(doc['duration_s'], 1)} s "
             "(flange pose in the base frame)")
    console().print(make_table(title, cols, rows))
