"""The real rig's commands against protocol-level fakes: python scripts/rehearse.py [PROFILE]

Starts the fake Meca500 and the coupled fake Net F/T (dentical.backends.fakes.rig), then runs
`dentical robot check`, `dentical ft read` and a 3 s `dentical run --mode drag` on them, as a
user would on the rig (docs/hardware.md#rehearsing-without-hardware).
"""

import subprocess
import sys

from dentical.backends.fakes.rig import FakeRig

if __name__ == "__main__":
    profile = sys.argv[1] if len(sys.argv) > 1 else "data/sample_drag/dentibot.toml"
    with FakeRig() as rig:
        ft = ["--ft", rig.ft.address, "--ft-http-port", str(rig.ft.http_port)]
        steps = [
            ["robot", "check", "--robot", rig.arm.address],
            ["ft", "read", *ft, "--samples", "500"],
            ["run", *rig.run_options(), "--spindle", "sim", "--mode", "drag", "--duration", "3",
             "--profile", profile, "--yes"],
        ]
        code = 0
        for args in steps:
            print("$ dentical " + " ".join(args), flush=True)
            code = max(code, subprocess.run([sys.executable, "-m", "dentical", *args]).returncode)
    sys.exit(code)
