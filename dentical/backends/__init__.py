"""Device back-ends behind the protocols of :mod:`.base`: the simulated rig (:mod:`.sim`), the
Meca500 (:mod:`.meca500`), the Net F/T box (:mod:`.netft`), the CiA 402 spindle drive
(:mod:`.spindle_canopen`), and protocol-level fakes of the three (:mod:`.fakes`).

The device libraries (mecademicpy, pynetft, canopen, python-can) are the optional extra
``devices``; a backend whose library is missing says so with :func:`needs_extra`.
"""

from __future__ import annotations

#: how to install the device libraries
DEVICES_EXTRA = 'pip install "dentical[devices]"'


def needs_extra(what: str, libraries: str) -> str:
    """The one-line message of a backend whose library is missing: what needs which, and how."""
    return f"{what} needs {libraries}: {DEVICES_EXTRA}"
