"""Shared helper for tests that drive the CLI in-process."""

from __future__ import annotations

from typer.testing import CliRunner

from flexplan.cli import app


def invoke(*args: str) -> tuple[int, str, str]:
    """Run ``flexplan ARGS`` in-process: exit code, stdout, stderr; no exception escapes."""
    result = CliRunner().invoke(app, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise AssertionError(f"exception escaped the CLI: {result.exception!r}")
    return result.exit_code, result.stdout, result.stderr
