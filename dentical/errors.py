"""Exceptions that the CLI turns into one-line messages (exit 2), never tracebacks."""

from __future__ import annotations


class DenticalError(Exception):
    """Base class: a problem the user can fix. The message is shown as is."""

    exit_code = 2


class InputError(DenticalError):
    """Malformed or out-of-range input (file, option or value)."""


class GeometryError(DenticalError):
    """Degenerate or ill-conditioned geometry: the solver refuses to answer."""


class DeviceError(DenticalError):
    """A device cannot be reached or answered wrongly."""

    exit_code = 3
