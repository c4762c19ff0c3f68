"""Meca500 (and any DH or URDF serial arm) kinematics: numpy, symbolic and Pinocchio."""
