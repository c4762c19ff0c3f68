"""Fixtures of the command tests: run the CLI in-process, check one-line refusals."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from dentical.cli import cli


def _run(*args, input=None):
    """``dentical ARGS`` through click's runner; arguments may be paths or numbers."""
    return CliRunner().invoke(cli, [str(a) for a in args], input=input)


def _one_line_error(result, *fragments) -> str:
    """Assert a clean refusal (exit 2, one line, no traceback) containing ``fragments``."""
    assert result.exit_code == 2, result.output
    text = result.stderr.strip()
    assert text.startswith("dentical: error: ") and "\n" not in text, text
    assert "Traceback" not in result.output and "internal error" not in text, text
    for f in fragments:
        assert f in text, text
    return text


@pytest.fixture(scope="session")
def run():
    """``run(*args, input=None)`` → click Result of ``dentical ARGS``."""
    return _run


@pytest.fixture(scope="session")
def one_line_error():
    """``one_line_error(result, *fragments)`` → the message of a clean one-line refusal."""
    return _one_line_error
