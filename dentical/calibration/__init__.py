"""Tool and sensor calibration, pure maths: TCP from touches, insertion axis, gravity.

Everything here takes and returns SI arrays (m, rad); units and files are the CLI's business.
"""
