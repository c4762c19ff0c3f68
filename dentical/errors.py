"""Exceptions that the CLI turns into one-line messages (exit 2), never tracebacks.

A library message says what is wrong and the remedy in the library's own terms ("compute the
insertion axis first"). ``remedy`` names that remedy with a key (``"axis"``, ``"gravity"``...),
so that a front end can add how to do it in its own terms: the CLI maps each key to a command
line, the runtime to its own advice.
"""

from __future__ import annotations


class DenticalError(Exception):
    """Base class: a problem the user can fix. The message is shown as is.

    Parameters
    ----------
    message : str
        One line: the problem, and where (file, line, column, key or value).
    remedy : str, optional
        Key of the step that fixes it, for front ends to spell out.
    """

    exit_code = 2

    def __init__(self, message: str, *, remedy: str | None = None):
        super().__init__(message)
        self.remedy = remedy


class InputError(DenticalError):
    """Malformed or out-of-range input (file, option or value)."""


class GeometryError(DenticalError):
    """Degenerate or ill-conditioned geometry: the solver refuses to answer."""


class DeviceError(DenticalError):
    """A device cannot be reached or answered wrongly."""

    exit_code = 3


class Advice(str):
    """A warning in the library's terms, with an optional remedy key as on DenticalError.

    It is a ``str``, so it prints and compares as its text.
    """

    remedy: str | None

    def __new__(cls, text: str, remedy: str | None = None):
        obj = super().__new__(cls, text)
        obj.remedy = remedy
        return obj

    @classmethod
    def where(cls, place: str, message: str) -> Advice:
        """``"place: message"``, keeping the message's remedy."""
        return cls(f"{place}: {message}", getattr(message, "remedy", None))
