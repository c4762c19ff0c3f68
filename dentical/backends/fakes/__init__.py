"""Protocol-level fakes of the rig's devices: servers that speak the real wire protocols.

Each fake lives in its own module (``meca500``, ``netft``, ``cia402``) and runs in a thread on
loopback or python-can's virtual bus, so the real client library talks to it exactly as to the
device. The tests use them, the bench measures the loop against them, and a person can rehearse
a session without hardware (docs/hardware-meca500.md#rehearsing-without-the-robot).
"""
