"""dentical: calibration, kinematics and control for robot-assisted root-canal treatment.

SI units inside (m, rad, N, N·m, s); mm and degrees only at the edges (CSV, CLI, SetTrf).
"""

__version__ = "0.1.0"
