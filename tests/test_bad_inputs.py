"""Bad input never gives a traceback (issue 9): the corpus in ``tests/inputs/bad/``.

Every case of ``tests/inputs/bad/cases.yaml`` runs one ``flexplan`` command on a broken
input and must end with the documented exit code (2: invalid input, nothing written),
nothing on stdout, and exactly one stderr line ``flexplan: error: FILE: FIELD: message``
naming the file and the field. Cases marked ``subprocess`` run as a real process, to
prove that no traceback reaches stderr outside the test runner either.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

from flexplan.cli import app

ROOT = Path(__file__).resolve().parent.parent
BAD = ROOT / "tests" / "inputs" / "bad"
MOLDS = ROOT / "molds"
PLIES = ROOT / "plies"
CASES: list[dict[str, Any]] = yaml.safe_load((BAD / "cases.yaml").read_text(encoding="utf-8"))
EXIT_INPUT = 2
ERROR_PREFIX = "flexplan: error: "
PYDANTIC_TAGS = ("constrained-", "literal[", "function-", "list[", "Value error")
#: Per-command timeout of the subprocess cases [s]; a hang is a failure too.
SUBPROCESS_TIMEOUT = 60.0


def _fill(text: str, tmp: Path) -> str:
    return text.format(bad=BAD, molds=MOLDS, plies=PLIES, tmp=tmp)


def run_cli(argv: list[str], *, stdin: bytes | None = None, as_subprocess: bool = False,
            cwd: Path | None = None) -> tuple[int, str, str]:
    """Run ``flexplan argv``: exit code, stdout and stderr."""
    if as_subprocess:
        proc = subprocess.run([sys.executable, "-m", "flexplan.cli", *argv], input=stdin,
                              capture_output=True, timeout=SUBPROCESS_TIMEOUT, cwd=cwd,
                              check=False)
        return (proc.returncode, proc.stdout.decode("utf-8", "replace"),
                proc.stderr.decode("utf-8", "replace"))
    result = CliRunner().invoke(app, argv, input=stdin)
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise AssertionError(f"exception escaped the CLI: {result.exception!r}")
    return result.exit_code, result.stdout, result.stderr


def assert_one_line_error(code: int, out: str, err: str, expected_code: int,
                          contains: list[str]) -> str:
    """Check the documented failure shape; return the message line."""
    assert "Traceback" not in out + err, err
    assert code == expected_code, f"exit {code}, stderr: {err!r}"
    assert out == "", f"stdout must stay empty on failure, got {out!r}"
    lines = err.splitlines()
    assert len(lines) == 1, f"stderr must be one line, got {lines!r}"
    line = lines[0]
    assert line.startswith(ERROR_PREFIX), line
    for tag in PYDANTIC_TAGS:  # field paths name fields, not pydantic's union members
        assert tag not in line, line
    for part in contains:
        assert part in line, f"{part!r} not in {line!r}"
    return line


def test_corpus_is_large_and_consistent() -> None:
    """At least 40 cases, unique ids, and every corpus file is used by some case."""
    assert len(CASES) >= 40
    ids = [c["id"] for c in CASES]
    assert len(ids) == len(set(ids))
    used = " ".join(" ".join(c["argv"]) + " " + c.get("stdin", "") for c in CASES)
    unused = [p.name for p in BAD.iterdir()
              if p.name != "cases.yaml" and f"{{bad}}/{p.name}" not in used]
    assert unused == []


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_bad_input(case: dict[str, Any], tmp_path: Path) -> None:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    argv = [_fill(a, out_dir) for a in case["argv"]]
    stdin = Path(_fill(case["stdin"], out_dir)).read_bytes() if "stdin" in case else None
    code, out, err = run_cli(argv, stdin=stdin, as_subprocess=case.get("subprocess", False),
                             cwd=out_dir)
    assert_one_line_error(code, out, err, case.get("exit", EXIT_INPUT),
                          [_fill(c, out_dir) for c in case["contains"]])
    # nothing written: no output file, no output folder, no partial leftovers
    assert sorted(p.name for p in out_dir.iterdir()) == []


def _check_argv(mold: Path) -> list[str]:
    return ["check", str(mold), "--ply", str(PLIES / "krogh2019-ex1.yaml")]


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode")
def test_unreadable_file_chmod(tmp_path: Path) -> None:
    """A mold file without read permission (only meaningful for a non-root user)."""
    mold = tmp_path / "secret.yaml"
    mold.write_bytes((MOLDS / "krogh2019-3d.yaml").read_bytes())
    mold.chmod(0)
    try:
        code, out, err = run_cli(_check_argv(mold))
    finally:
        mold.chmod(0o644)
    assert_one_line_error(code, out, err, EXIT_INPUT, ["secret.yaml", "permission denied"])


def test_unreadable_file_socket(tmp_path: Path) -> None:
    """A path that exists but cannot be opened even by root: a Unix socket (ENXIO).

    Tests run as root in CI, where ``chmod 000`` does not stop reading; opening a socket
    fails for every user, so this case really exercises the unreadable-file path.
    """
    path = tmp_path / "mold.yaml"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        sock.bind(str(path))
        code, out, err = run_cli(_check_argv(path))
    finally:
        sock.close()
    assert_one_line_error(code, out, err, EXIT_INPUT, ["mold.yaml", "cannot be read"])


def test_broken_symlink(tmp_path: Path) -> None:
    link = tmp_path / "mold.yaml"
    link.symlink_to(tmp_path / "gone.yaml")
    code, out, err = run_cli(_check_argv(link))
    assert_one_line_error(code, out, err, EXIT_INPUT, ["mold.yaml", "not found"])


@pytest.mark.parametrize("text", ["[" * 100_000, "a: " * 50_000])
def test_deeply_nested_yaml(tmp_path: Path, text: str) -> None:
    """Pathological nesting is an input error, not a RecursionError (exit 1)."""
    mold = tmp_path / "deep.yaml"
    mold.write_text(text)
    code, out, err = run_cli(_check_argv(mold))
    assert_one_line_error(code, out, err, EXIT_INPUT, ["deep.yaml"])


def test_deeply_nested_json(tmp_path: Path) -> None:
    pos = tmp_path / "deep.json"
    pos.write_text("[" * 100_000)
    code, out, err = run_cli(["simulate", str(MOLDS / "krogh2019-3d.yaml"), "--ply",
                              str(PLIES / "krogh2019-ex1.yaml"), "--grippers", str(pos)])
    assert_one_line_error(code, out, err, EXIT_INPUT, ["deep.json", "nested too deeply"])


def test_failed_targets_keeps_existing_output(tmp_path: Path) -> None:
    """A failing run leaves an existing output file exactly as it was."""
    out_file = tmp_path / "targets.json"
    out_file.write_text("previous\n")
    code, out, err = run_cli(["targets", str(MOLDS / "krogh2019-3d.yaml"), "--ply",
                              str(BAD / "ply-net-leaves-domain.yaml"), "-o", str(out_file)])
    assert_one_line_error(code, out, err, EXIT_INPUT, ["ply-net-leaves-domain.yaml"])
    assert out_file.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["targets.json"]
