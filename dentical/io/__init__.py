"""Edges of the package: CSV, calibration profiles, units and atomic file writes."""
