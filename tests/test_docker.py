"""The Dockerfile keeps in step with the package (no container engine runs here).

Static checks parse the Dockerfile and .dockerignore; the slow test runs the image's
install steps in a fresh virtual environment from a copy of the build context.
"""

from __future__ import annotations

import json
import os
import re
import runpy
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest
from packaging.specifiers import SpecifierSet
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
#: pip options that change how, not what, is installed.
NEUTRAL_PIP_OPTIONS = {"--no-cache-dir", "-q", "--quiet", "--no-input", "-U", "--upgrade",
                       "--disable-pip-version-check"}


@dataclass(frozen=True)
class Instruction:
    keyword: str
    args: str


def parse_dockerfile(path: Path) -> list[Instruction]:
    """Instructions of a Dockerfile: comments dropped, continuation lines joined."""
    out: list[Instruction] = []
    pending = ""
    for raw in path.read_text(encoding="utf-8").splitlines():
        line = raw.strip()
        if not pending and (not line or line.startswith("#")):
            continue
        if line.startswith("#"):  # a comment inside a continued instruction
            continue
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        full = (pending + line).strip()
        pending = ""
        keyword, _, args = full.partition(" ")
        out.append(Instruction(keyword.upper(), args.strip()))
    return out


def exec_form(args: str) -> list[str]:
    """The JSON (exec) form of ENTRYPOINT/CMD."""
    value = json.loads(args)
    assert isinstance(value, list) and all(isinstance(v, str) for v in value)
    return value


def shell_commands(run_args: str) -> list[list[str]]:
    """The simple commands of a RUN line, split on && and ;."""
    commands: list[list[str]] = [[]]
    for token in shlex.split(run_args):
        if token in ("&&", ";", "||"):
            commands.append([])
        else:
            commands[-1].append(token)
    return [c for c in commands if c]


def pip_install_targets(command: list[str]) -> tuple[str, ...] | None:
    """What a ``pip install`` command installs (neutral options dropped), else None."""
    for i, token in enumerate(command):
        if Path(token).name in ("pip", "pip3") and command[i + 1:i + 2] == ["install"]:
            return tuple(t for t in command[i + 2:] if t not in NEUTRAL_PIP_OPTIONS)
    return None


@dataclass(frozen=True)
class ProjectInstall:
    """A ``pip install`` of this repository: editable or not, with which extras."""

    editable: bool
    extras: frozenset[str]
    targets: tuple[str, ...]  #: the pip arguments, neutral options dropped


def project_install(targets: tuple[str, ...]) -> ProjectInstall | None:
    """The install of this repository (``.`` or ``.[extra,...]``) that ``targets`` make."""
    for t in targets:
        m = re.fullmatch(r"\.(?:\[([\w,\s-]*)\])?", t)
        if m:
            extras = frozenset(e.strip() for e in (m.group(1) or "").split(",") if e.strip())
            return ProjectInstall("-e" in targets or "--editable" in targets, extras, targets)
    return None


def documented_installs(paths: list[Path]) -> list[ProjectInstall]:
    """Installs of this repository that the lines of ``paths`` run or tell users to run."""
    found: list[ProjectInstall] = []
    for path in paths:
        for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
            if "pip" not in line or "install" not in line:
                continue
            try:
                tokens = shlex.split(line.strip().strip("`").split(" #")[0])
            except ValueError:
                continue
            for cmd in shell_commands(shlex.join(tokens)):
                targets = pip_install_targets(cmd)
                install = project_install(targets) if targets else None
                if install is not None:
                    found.append(install)
    return found


def _glob_regex(pattern: str) -> re.Pattern[str]:
    out, i = "", 0
    while i < len(pattern):
        if pattern.startswith("**/", i):
            out, i = out + "(?:.*/)?", i + 3
        elif pattern.startswith("**", i):
            out, i = out + ".*", i + 2
        elif pattern[i] == "*":
            out, i = out + "[^/]*", i + 1
        elif pattern[i] == "?":
            out, i = out + "[^/]", i + 1
        else:
            out, i = out + re.escape(pattern[i]), i + 1
    return re.compile(out + r"\Z")


def dockerignored(rel: str, patterns: list[str]) -> bool:
    """Whether Docker leaves ``rel`` out of the build context (moby's pattern rules)."""
    parts = rel.split("/")
    candidates = ["/".join(parts[:k]) for k in range(1, len(parts) + 1)]
    matched = False
    for raw in patterns:
        exclusion = raw.startswith("!")
        pat = raw[1:] if exclusion else raw
        pat = pat.strip().strip("/")
        if exclusion != matched:
            continue
        if any(_glob_regex(pat).match(c) for c in candidates):
            matched = not exclusion
    return matched


def dockerignore_patterns() -> list[str]:
    path = ROOT / ".dockerignore"
    if not path.is_file():
        return []
    return [line.strip() for line in path.read_text(encoding="utf-8").splitlines()
            if line.strip() and not line.strip().startswith("#")]


def context_files(src: str) -> list[str]:
    """Files under a COPY source (relative to the repository), caches and the compiled
    kernel an editable install builds in place (``*.so``) left out."""
    path = ROOT / src
    if path.is_file():
        return [src]
    return sorted(str(p.relative_to(ROOT)) for p in path.rglob("*") if p.is_file()
                  and "__pycache__" not in p.parts and not p.name.endswith((".pyc", ".so")))


@pytest.fixture(scope="module")
def dockerfile() -> list[Instruction]:
    return parse_dockerfile(ROOT / "Dockerfile")


@pytest.fixture(scope="module")
def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _copies(dockerfile: list[Instruction]) -> list[tuple[list[str], str]]:
    out = []
    for ins in dockerfile:
        if ins.keyword == "COPY":
            tokens = [t for t in shlex.split(ins.args) if not t.startswith("--")]
            out.append((tokens[:-1], tokens[-1]))
    return out


def _install_step(dockerfile: list[Instruction]) -> tuple[int, list[str]]:
    """Index of the RUN that installs the package, and its pip command."""
    for k, ins in enumerate(dockerfile):
        if ins.keyword == "RUN":
            for cmd in shell_commands(ins.args):
                if pip_install_targets(cmd) is not None:
                    return k, cmd
    raise AssertionError("the Dockerfile installs nothing with pip")


def _install_commands(dockerfile: list[Instruction]) -> list[tuple[str, ...]]:
    return [t for ins in dockerfile if ins.keyword == "RUN"
            for cmd in shell_commands(ins.args) if (t := pip_install_targets(cmd)) is not None]


def test_base_image_python_satisfies_requires_python(dockerfile, pyproject) -> None:
    base = [i.args for i in dockerfile if i.keyword == "FROM"]
    assert len(base) == 1, "one stage expected"
    m = re.fullmatch(r"python:(\d+\.\d+)(?:\.\d+)?-slim(?:-\w+)?", base[0])
    assert m, f"base image {base[0]!r} is not a slim python image"
    assert Version(m.group(1)) in SpecifierSet(pyproject["project"]["requires-python"])


def test_entrypoint_is_the_console_script(dockerfile, pyproject) -> None:
    entry = [exec_form(i.args) for i in dockerfile if i.keyword == "ENTRYPOINT"]
    assert entry == [["flexplan"]]
    assert pyproject["project"]["scripts"]["flexplan"] == "flexplan.cli:main"


def test_runs_as_a_user_it_creates_and_works_in_data(dockerfile) -> None:
    users = [i.args for i in dockerfile if i.keyword == "USER"]
    assert users and users[-1].split(":")[0] not in ("root", "0")
    created = [i.args for i in dockerfile if i.keyword == "RUN" and "useradd" in i.args]
    assert any(shlex.split(a)[-1] == users[-1].split(":")[0] for a in created)
    workdirs = [i.args for i in dockerfile if i.keyword == "WORKDIR"]
    assert workdirs[-1] == "/data"
    # the user is set after the install, so pip wrote to the system site-packages
    kinds = [i.keyword for i in dockerfile]
    assert kinds.index("USER") > _install_step(dockerfile)[0]


def test_install_command_is_the_documented_one(dockerfile, pyproject) -> None:
    installs = _install_commands(dockerfile)
    assert installs == [(".",)], f"the image should install the repository itself: {installs}"
    assert "--no-cache-dir" in _install_step(dockerfile)[1], "keep pip's cache out of the image"
    image = project_install(installs[0])
    assert image is not None and not image.editable, "the sources are removed after install"
    # README and CI install the same repository (editable, with development extras); the
    # image takes no extra that they do not, and only extras the package declares
    readme_ci = [p for p in (ROOT / "README.md", *sorted((ROOT / ".ci").glob("*")))
                 if p.is_file()]
    dev = documented_installs(readme_ci)
    assert dev, "README.md or .ci/ should say how to install the package"
    assert image.extras <= set().union(*(d.extras for d in dev))
    assert image.extras <= set(pyproject["project"].get("optional-dependencies", {}))
    # the plain (non-editable) command is documented where users look for it
    plain = [d.targets for d in documented_installs([*readme_ci, ROOT / "docs" / "deploy.md"])
             if not d.editable]
    assert installs[0] in plain, f"document `pip install {' '.join(installs[0])}`: {plain}"


def test_copied_files_exist_and_reach_the_build_context(dockerfile, pyproject) -> None:
    patterns = dockerignore_patterns()
    copies = _copies(dockerfile)
    assert copies
    for sources, _ in copies:
        for src in sources:
            assert (ROOT / src).exists(), f"COPY {src}: not in the repository"
            files = context_files(src)
            assert files, f"COPY {src}: empty"
            left_out = [f for f in files if dockerignored(f, patterns)]
            assert not left_out, f"COPY {src}: .dockerignore leaves out {left_out[:5]}"
    # what the install needs is copied before it runs
    install_at = _install_step(dockerfile)[0]
    before = {s for k, i in enumerate(dockerfile) if i.keyword == "COPY" and k < install_at
              for s in shlex.split(i.args)[:-1]}
    needed = {"pyproject.toml", pyproject["project"]["readme"],
              *pyproject["tool"]["setuptools"]["packages"]["find"]["include"]}
    assert {n.rstrip("*") for n in needed} <= before


def test_dockerignore_keeps_caches_and_git_out() -> None:
    patterns = dockerignore_patterns()
    for rel in (".git/config", "flexplan/__pycache__/cli.cpython-311.pyc", "tests/test_docker.py",
                "flexplan.egg-info/PKG-INFO",
                "flexplan/cable/_cbeam.cpython-311-x86_64-linux-gnu.so",
                "flexplan/drape/_cdrape.cpython-311-x86_64-linux-gnu.so",
                "flexplan/geometry/_cpoly.cpython-311-x86_64-linux-gnu.so"):
        assert dockerignored(rel, patterns), rel
    for rel in ("flexplan/cli.py", "pyproject.toml", "molds/krogh2019-2d.yaml"):
        assert not dockerignored(rel, patterns), rel


def test_dockerfile_parser_and_matcher_on_known_cases() -> None:
    assert shell_commands("pip install --no-cache-dir . && cd / && rm -rf /src") == [
        ["pip", "install", "--no-cache-dir", "."], ["cd", "/"], ["rm", "-rf", "/src"]]
    assert pip_install_targets(["python", "-m", "pip", "install", "-q", ".[plot]"]) == (
        ".[plot]",)
    assert pip_install_targets(["ls"]) is None
    dev = project_install((".[dev, plot]", "-e"))
    assert dev is not None and dev.editable and dev.extras == {"dev", "plot"}
    assert project_install(("numpy",)) is None
    assert dockerignored("a/b/c.pyc", ["**/*.pyc"])
    assert not dockerignored("a/b.py", ["*", "!a"])
    assert dockerignored("a/__pycache__/x", ["*", "!a", "**/__pycache__"])


@pytest.mark.slow
def test_install_steps_work_in_a_fresh_virtual_environment(tmp_path: Path, dockerfile) -> None:
    """Replay the image's install: COPY into a fresh context, the same pip command, run it."""
    context = tmp_path / "src"
    patterns = dockerignore_patterns()
    install_at, cmd = _install_step(dockerfile)
    for ins in dockerfile[:install_at]:
        if ins.keyword != "COPY":
            continue
        *sources, dest = shlex.split(ins.args)
        for src in sources:
            # this replay keeps the repository's layout; the Dockerfile must too
            assert dest in (".", "./") or dest.rstrip("/") in (src, f"./{src}"), ins.args
            for rel in context_files(src):
                if not dockerignored(rel, patterns):
                    (context / rel).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(ROOT / rel, context / rel)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [str(venv / "bin" / "python"), "-m", "pip", *cmd[cmd.index("install"):]]
    done = subprocess.run(pip, cwd=context, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    exe = venv / "bin" / "flexplan"
    version = subprocess.run([str(exe), "--version"], capture_output=True, text=True,
                             cwd=tmp_path, check=True)
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert meta["tool"]["setuptools"]["dynamic"]["version"] == {
        "attr": "flexplan._version.__version__"}  # the version's one place
    written = runpy.run_path(str(ROOT / "flexplan" / "_version.py"))["__version__"]
    assert version.stdout.strip() == f"flexplan {written}"
    # the installed copy (not the repository) answers, and the kits check from a clean cwd
    check = subprocess.run([str(exe), "check", str(ROOT / "molds" / "krogh2019-2d.yaml"),
                            "--ply", str(ROOT / "plies" / "krogh2019-2d.yaml")],
                           capture_output=True, text=True, cwd=tmp_path)
    assert check.returncode == 0, check.stderr
    where = subprocess.run([str(venv / "bin" / "python"), "-c",
                            "import flexplan; print(flexplan.__file__)"], capture_output=True,
                           text=True, cwd=tmp_path, check=True)
    assert str(venv) in where.stdout
    # the compiled kernels are built where a C compiler is (the image installs one)
    if shutil.which((sysconfig.get_config_var("CC") or "cc").split()[0]):
        for name in ("flexplan.cable._cbeam", "flexplan.drape._cdrape",
                     "flexplan.geometry._cpoly"):
            kernel = subprocess.run([str(venv / "bin" / "python"), "-c",
                                     f"import {name} as k; print(k.__file__)"],
                                    capture_output=True, text=True, cwd=tmp_path)
            assert kernel.returncode == 0 and str(venv) in kernel.stdout, kernel.stderr


# --------------------------------------------------------------------------- Kubernetes


@pytest.fixture(scope="module")
def k8s_job() -> dict:
    import yaml

    return yaml.safe_load((ROOT / "examples" / "k8s-job.yaml").read_text(encoding="utf-8"))


def test_k8s_job_is_an_indexed_job_of_this_image(k8s_job: dict, dockerfile) -> None:
    spec = k8s_job["spec"]
    assert (k8s_job["apiVersion"], k8s_job["kind"]) == ("batch/v1", "Job")
    assert spec["completionMode"] == "Indexed"
    pod = spec["template"]["spec"]
    assert pod["restartPolicy"] == "Never"  # podFailurePolicy needs it
    (container,) = pod["containers"]
    assert "JOB_COMPLETION_INDEX" in container["args"][0]
    mounts = {m["mountPath"] for m in container["volumeMounts"]}
    assert {"/data", "/tmp"} <= mounts
    user = next(i.args for i in reversed(dockerfile) if i.keyword == "USER")
    uid = next(shlex.split(i.args)[shlex.split(i.args).index("--uid") + 1]
               for i in dockerfile if i.keyword == "RUN" and f" {user}" in i.args
               and "--uid" in i.args)
    assert str(pod["securityContext"]["runAsUser"]) == uid
    # exit codes 2 and 3 are flexplan's answers, not to be retried
    rule = spec["podFailurePolicy"]["rules"][0]
    assert rule["action"] == "FailIndex" and rule["onExitCodes"]["values"] == [2, 3]
    assert spec["completions"] == len(list((ROOT / "examples" / "jobs").glob("*.yaml")))


def test_deploy_doc_shows_the_k8s_example_verbatim() -> None:
    doc = (ROOT / "docs" / "deploy.md").read_text(encoding="utf-8")
    example = (ROOT / "examples" / "k8s-job.yaml").read_text(encoding="utf-8")
    assert f"```yaml\n{example}```" in doc


def test_k8s_pod_script_runs_the_indexed_job_file(k8s_job: dict, tmp_path: Path) -> None:
    """The pod's shell script, with /data pointed at a local folder."""
    bindir = Path(sys.executable).parent
    if shutil.which("flexplan", path=str(bindir)) is None:
        pytest.skip("needs the flexplan console script next to the interpreter")
    script = k8s_job["spec"]["template"]["spec"]["containers"][0]["args"][0]
    data = tmp_path / "data"
    broken = (ROOT / "plies" / "krogh2019-2d.yaml").read_text().replace("EI: 1.0e-5", "EI: 0")
    (data / "jobs").mkdir(parents=True)
    (data / "broken.yaml").write_text(broken)
    (data / "jobs" / "a.yaml").write_text(f"mold: {ROOT}/molds/krogh2019-2d.yaml\n"
                                          f"ply: {ROOT}/plies/krogh2019-2d.yaml\n")
    (data / "jobs" / "b.yaml").write_text(f"mold: {ROOT}/molds/krogh2019-2d.yaml\n"
                                          "ply: ../broken.yaml\nstrategy: linear\n")
    env = {**os.environ, "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}"}

    def pod(index: int) -> subprocess.CompletedProcess[str]:
        return subprocess.run(["/bin/sh", "-c", script.replace("/data", str(data))],
                              env={**env, "JOB_COMPLETION_INDEX": str(index)},
                              capture_output=True, text=True, timeout=120)

    done = pod(1)  # b.yaml: invalid, so fast
    assert done.returncode == 2, done.stderr
    (line,) = (data / "runs" / "b" / "manifest.jsonl").read_text().splitlines()
    assert json.loads(line)["status"] == "invalid"
    assert not (data / "runs" / "a").exists(), "index 1 ran only the second job file"
    done = pod(2)
    assert done.returncode == 2 and "only 2 job files" in done.stderr

