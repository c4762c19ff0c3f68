"""Protocol-level fakes of the rig's devices: servers that speak the real wire protocols.

Each fake lives in its own module (``meca500``, ``netft``, ``cia402``) and runs in a thread on
loopback or python-can's virtual bus, so the real client library talks to it exactly as to the
device. The tests use them, the bench measures the loop against them, and a person can rehearse
a session without hardware (docs/hardware-meca500.md#rehearsing-without-the-robot).
"""

import os as _os


def hardware_priority() -> bool:
    """Give the calling thread real-time scheduling (SCHED_FIFO) where the OS allows it.

    A fake stands in for hardware, whose timing does not depend on what the PC is doing: on a
    loaded two-core machine an ordinary thread can wait several milliseconds for a core, longer
    than the supervisor's 5 ms staleness limit. Returns False (and changes nothing) where the
    process may not (no privilege, not Linux).
    """
    try:
        _os.sched_setscheduler(0, _os.SCHED_FIFO, _os.sched_param(10))
    except (AttributeError, OSError):
        return False
    return True


def wait_for_ctrl_c() -> None:
    """Block until Ctrl-C: a fake's ``python -m`` entry point serving a person's rehearsal."""
    import time

    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
