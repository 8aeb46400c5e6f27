"""The ``flexplan`` command line: a thin layer over the library.

Each command parses its arguments, calls one library function, prints, and maps
exceptions to the documented exit codes:

==== =====================================================================
0    ok
1    internal error (a bug: please report it with the inputs)
2    invalid input: a file or a field is wrong; nothing was written
3    no feasible drape: plan.json with diagnostics, no setpoints
130  interrupted (SIGINT/SIGTERM); nothing was written
==== =====================================================================

Data goes to stdout (JSON) or to files; messages go to stderr.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import signal
import sys
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer

from flexplan import __version__
from flexplan.errors import (
    EXIT_INFEASIBLE,
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    FlexplanError,
    InfeasibleDrapeError,
    InputError,
)
from flexplan.heap import return_freed_memory

app = typer.Typer(
    name="flexplan",
    help="Gripper trajectories for robotic draping of woven prepreg plies "
    "(Krogh, Sherwood & Jakobsen 2019).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

MoldArg = Annotated[str, typer.Argument(help="mold YAML file ('-' for stdin)", metavar="MOLD")]
PlyOpt = Annotated[str, typer.Option("--ply", help="ply YAML file ('-' for stdin)")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="no messages on stderr")]


class _InterruptedError(Exception):
    pass


def _on_signal(signum: int, frame: object) -> NoReturn:
    raise _InterruptedError(signal.Signals(signum).name)


def _fail(message: str, code: int) -> NoReturn:
    typer.echo(f"flexplan: error: {message}", err=True)
    raise typer.Exit(code)


def run_guarded(fn: Callable[[], int | None]) -> None:
    """Run a command body, turning exceptions into one-line messages and exit codes."""
    return_freed_memory()  # this process's heap policy (``flexplan.heap``)
    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    try:
        code = fn() or EXIT_OK
    except typer.Exit:
        raise
    except InputError as exc:
        _fail(str(exc), EXIT_INPUT)
    except InfeasibleDrapeError as exc:
        _fail(str(exc), EXIT_INFEASIBLE)
    except (_InterruptedError, KeyboardInterrupt) as exc:
        _fail(f"interrupted ({exc or 'SIGINT'}); nothing was written", EXIT_INTERRUPTED)
    except FlexplanError as exc:
        _fail(str(exc), EXIT_INTERNAL)
    except BrokenPipeError:
        sys.stderr.close()
        raise typer.Exit(EXIT_OK) from None
    except Exception as exc:
        _fail(f"internal error: {type(exc).__name__}: {exc} (please report this with the "
              "input files)", EXIT_INTERNAL)
    raise typer.Exit(code)


def _setup_logging(quiet: bool) -> None:
    logging.basicConfig(level=logging.ERROR if quiet else logging.WARNING,
                        format="flexplan: %(levelname)s: %(message)s", stream=sys.stderr)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"flexplan {__version__}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="print the version and exit")] = False,
) -> None:
    """flexplan: plan, check and export robotic drapes."""


def _emit(text: str, output: str | None) -> None:
    """Write ``text`` to ``output`` atomically, or to stdout."""
    if output is None or output == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    from flexplan.export import write_text

    path = Path(output)
    tmp = path.with_name(f".{path.name}.partial")
    try:
        write_text(tmp, text)
        tmp.replace(path)
    except OSError as exc:
        with contextlib.suppress(OSError):  # e.g. the parent is a file: nothing to remove
            tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write ({exc.strerror or exc})", file=output) from None


# --------------------------------------------------------------------------- schema


class SchemaKind(StrEnum):
    mold = "mold"
    ply = "ply"
    settings = "settings"
    all = "all"


@app.command()
def schema(
    kind: Annotated[SchemaKind, typer.Argument(help="which input kind")] = SchemaKind.all,
) -> None:
    """Print the JSON Schema of the input files (mold, ply, settings)."""

    def body() -> None:
        from flexplan.config.models import MoldFile, PlyFile, SettingsFile

        models = {"mold": MoldFile, "ply": PlyFile, "settings": SettingsFile}
        if kind is SchemaKind.all:
            doc: dict[str, Any] = {k: m.model_json_schema() for k, m in models.items()}
        else:
            doc = models[kind.value].model_json_schema()
        sys.stdout.write(json.dumps(doc, indent=1) + "\n")

    run_guarded(body)


# --------------------------------------------------------------------------- check / targets


@app.command()
def check(mold: MoldArg, ply: PlyOpt, quiet: QuietOpt = False) -> None:
    """Validate a mold and a ply file and print a short summary."""

    def body() -> None:
        _setup_logging(quiet)
        from flexplan.config import load_problem
        from flexplan.targets import choose_seed, compute_targets, start_positions

        problem = load_problem(mold, ply)
        targets = compute_targets(problem)
        seed = choose_seed(problem, targets)
        start_positions(problem, targets, seed)
        g = problem.ply.grid
        lines = [
            f"mold     {problem.mold_name}: {problem.surface.dim}D, "
            f"{problem.surface.domain_text()}",
            f"ply      {problem.ply.name}: {g.nx}x{g.ny} grippers, pitch "
            f"{g.pitch_x * 1e3:g} x {g.pitch_y * 1e3:g} mm",
            f"targets  {problem.targets.method}; seed "
            f"{'highest mold point' if problem.surface.dim == 2 else g.ids[seed]}",
        ]
        for k, gid in enumerate(targets.ids):
            x, y, z = targets.points[k]
            lines.append(f"  {gid:<6} [{x:.4f}, {y:.4f}, {z:.4f}] m")
        lines.append(f"max shear {math.degrees(targets.max_net_shear):.2f} deg (locking "
                     f"{math.degrees(problem.ply.material.locking_angle):.1f} deg)")
        for w in targets.warnings:
            lines.append(f"warning: {w}")
        lines.append("ok")
        sys.stdout.write("\n".join(lines) + "\n")

    run_guarded(body)


@app.command()
def targets(
    mold: MoldArg,
    ply: PlyOpt,
    output: Annotated[str | None, typer.Option("-o", "--output",
                                               help="write here instead of stdout")] = None,
    no_net: Annotated[bool, typer.Option("--no-net", help="leave the net out")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Compute the gripper target points (kinematic mapping) as JSON."""

    def body() -> None:
        _setup_logging(quiet)
        from flexplan.config import load_problem
        from flexplan.export import dumps, targets_document
        from flexplan.targets import compute_targets

        problem = load_problem(mold, ply)
        t = compute_targets(problem)
        _emit(dumps(targets_document(problem, t, include_net=not no_net)), output)

    run_guarded(body)


def _read_json(path: str, what: str) -> Any:
    from flexplan.config.loader import read_bytes

    name, data = read_bytes(path)
    try:
        return json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not valid JSON ({exc})".splitlines()[0], file=name) from None
    except RecursionError:
        raise InputError("JSON nested too deeply", file=name) from None


@app.command()
def simulate(
    mold: MoldArg,
    ply: PlyOpt,
    grippers: Annotated[str, typer.Option("--grippers", help="JSON {id: [x, y, z]} [m] "
                                          "('-' for stdin)")],
    contact: Annotated[str | None, typer.Option("--contact", help="contact state JSON "
                                                "(from a previous simulate)")] = None,
    output: Annotated[str | None, typer.Option("-o", "--output",
                                               help="write here instead of stdout")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Hang the cable ply model from given gripper positions; print the ply state as JSON."""

    def body() -> None:
        _setup_logging(quiet)
        from flexplan.config import load_problem
        from flexplan.config.loader import check_one_stdin
        from flexplan.export import dumps
        from flexplan.simulate import simulate as run

        check_one_stdin(mold=mold, ply=ply, grippers=grippers, contact=contact)
        problem = load_problem(mold, ply)
        pos = _read_json(grippers, "grippers")
        state = _read_json(contact, "contact") if contact is not None else None
        doc = run(problem, pos, state, positions_source=grippers,
                  contact_source=contact or "contact")
        _emit(dumps(doc), output)

    run_guarded(body)


class Strategy(StrEnum):
    optimized = "optimized"
    linear = "linear"


def _progress_printer(enabled: bool) -> Callable[[dict[str, Any]], None] | None:
    if not enabled:
        return None

    def show(info: dict[str, Any]) -> None:
        if "attempt" in info:  # step_method auto: another plan from the start
            how = info["attempt"]
            if "trust_radius" in info:
                how += f" from a first trust radius of {info['trust_radius']:g} move limits"
            sys.stderr.write(f"\nflexplan: the {info['after']} plan is not ok "
                             f"({info['reason'][:80]}); planning again with {how}\n")
            return
        sys.stderr.write(f"\rflexplan: iteration {info['iteration']:4d}  {info['phase']:<6}  "
                         f"placed {info['placed']}/{info['grippers']}  "
                         f"contact segments {info['segments']}   ")
        sys.stderr.flush()

    return show


@app.command()
def plan(
    mold: MoldArg,
    ply: PlyOpt,
    output: Annotated[str, typer.Option("-o", "--output", help="output folder")],
    settings: Annotated[str | None, typer.Option("--settings",
                                                 help="settings YAML overriding the ply's")] = None,
    strategy: Annotated[Strategy, typer.Option("--strategy", help="optimized or linear")] = (
        Strategy.optimized),
    as_json: Annotated[bool, typer.Option("--json", help="summary as one JSON object")] = False,
    plots: Annotated[bool, typer.Option("--plots", help="also write PNG figures")] = False,
    workers: Annotated[int | None, typer.Option(
        "--workers", "-j", min=1, max=64,
        help="processes for step_method auto's plans: the next one runs beside the "
        "current one, the same plan sooner when one is not ok [default: one per core, "
        "at most 2]")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Plan the drape, time-parametrize it and write the robot programs to OUTDIR."""

    def body() -> int:
        _setup_logging(quiet)
        from flexplan.config import load_problem
        from flexplan.pipeline import run_plan

        if plots:
            from flexplan.plots import require_matplotlib

            require_matplotlib()  # before anything is written: exit 2 leaves nothing behind
        problem = load_problem(mold, ply, settings)
        show = _progress_printer(not quiet and sys.stderr.isatty())
        outcome = run_plan(problem, output, strategy=strategy.value, progress=show,
                           workers=workers)
        if show:
            sys.stderr.write("\n")
        if plots:
            from flexplan.plots import plot_folder

            plot_folder(Path(output))
        s = outcome.summary
        if as_json:
            sys.stdout.write(json.dumps(s) + "\n")
        else:
            dur = s["drape_duration_s"]
            method = ""
            if s["step_method"]:
                after = (f", after {s['earlier_attempts']} plan(s) not ok"
                         if s["earlier_attempts"] else "")
                method = f" (step method {s['step_method']}{after})"
            lines = [
                f"status            {s['status']}" + (f" ({s['reason']})" if s["reason"] else ""),
                f"iterations        {s['iterations']}{method}",
                f"max target error  {s['max_target_error_mm']:.2f} mm",
                f"contact segments  {s['max_contact_segments']} (max over the drape)",
                f"bridging gap      {s['max_bridging_gap_mm']:.2f} mm",
                f"drape duration    {'-' if dur is None else f'{dur:.2f} s'}",
                f"planning time     {s['planning_time_s']:.2f} s",
                f"output            {s['output']}",
            ]
            sys.stdout.write("\n".join(lines) + "\n")
        if outcome.exit_code == EXIT_INFEASIBLE and not quiet:
            typer.echo(f"flexplan: no feasible drape: {s['reason']}", err=True)
        return outcome.exit_code

    run_guarded(body)


# --- commands of other modules register here (each module adds its own commands to app)
# [plot/report commands]

OutdirArg = Annotated[str, typer.Argument(help="output folder of 'flexplan plan'",
                                          metavar="OUTDIR")]
IterationsOpt = Annotated[str | None, typer.Option(
    "--iterations", help="waypoints of the drape sequence, e.g. 1,12,24 (0 = start); "
    "default: about six spread evenly, first and last included")]
InputMoldOpt = Annotated[str | None, typer.Option(
    "--mold", help="mold YAML, if not where plan.json says (to draw the ply)")]
InputPlyOpt = Annotated[str | None, typer.Option(
    "--ply", help="ply YAML, if not where plan.json says (to draw the ply)")]


ColorOpt = Annotated[str, typer.Option("--color", help="colour 3D ply cells by height or "
                                        "shear")]


@app.command()
def plot(outdir: OutdirArg, iterations: IterationsOpt = None, color: ColorOpt = "height",
         mold: InputMoldOpt = None, ply: InputPlyOpt = None, quiet: QuietOpt = False) -> None:
    """Write PNG figures of a plan into OUTDIR/figures/ (needs 'flexplan\\[plot]')."""

    def body() -> None:
        _setup_logging(quiet)
        from flexplan.plots import parse_iterations, plot_folder

        figures = plot_folder(Path(outdir), parse_iterations(iterations),
                              color_by=color, mold=mold, ply=ply)
        sys.stdout.write("".join(f"{f.path}\n" for f in figures))

    run_guarded(body)


@app.command()
def report(
    outdir: OutdirArg,
    output: Annotated[str | None, typer.Option("-o", "--output",
                                               help="page to write (default "
                                               "OUTDIR/report.html)")] = None,
    iterations: IterationsOpt = None, color: ColorOpt = "height",
    mold: InputMoldOpt = None, ply: InputPlyOpt = None, quiet: QuietOpt = False,
) -> None:
    """Write one self-contained HTML report of a plan (needs 'flexplan\\[plot]')."""

    def body() -> None:
        _setup_logging(quiet)
        from flexplan.plots import parse_iterations
        from flexplan.report import write_report

        path = write_report(Path(outdir), parse_iterations(iterations), output=output,
                            color_by=color, mold=mold, ply=ply)
        sys.stdout.write(f"{path}\n")

    run_guarded(body)

# [batch command]


@app.command()
def batch(
    jobs: Annotated[list[str], typer.Argument(help="job YAML files, or folders of them "
                                              "(*.yaml, *.yml)", metavar="JOB...")],
    output: Annotated[str, typer.Option("-o", "--output", help="output root: one folder per "
                                        "job and manifest.jsonl")],
    workers: Annotated[int | None, typer.Option("--workers", "-j", min=1,
                                                help="worker processes (default: "
                                                "min(jobs, CPUs))")] = None,
    force: Annotated[bool, typer.Option("--force", help="re-run jobs whose output is "
                                        "complete")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="summary as one JSON object")] = False,
    quiet: QuietOpt = False,
) -> None:
    """Run many plan jobs in parallel: OUTROOT/<job>/ each, and OUTROOT/manifest.jsonl.

    Exit code: 0 all ok (or skipped, ok); 3 some infeasible, none worse; 2 some invalid
    (or bad arguments: nothing run); 1 some internal error; 130 interrupted.
    """

    def body() -> int:
        _setup_logging(quiet)
        from flexplan.batch import JobResult, collect_jobs, run_batch

        found = collect_jobs(jobs)

        def progress(r: JobResult, done: int, total: int) -> None:
            if not quiet:
                typer.echo(f"flexplan: [{done}/{total}] {r.name}: {r.status} "
                           f"({r.duration_s:.1f} s){': ' + r.message if r.message else ''}",
                           err=True)

        try:
            result = run_batch(found, output, workers=workers, force=force, on_result=progress)
        except (_InterruptedError, KeyboardInterrupt) as exc:
            _fail(f"interrupted ({exc or 'SIGINT'}); the finished jobs are in "
                  f"{Path(output) / 'manifest.jsonl'}", EXIT_INTERRUPTED)
        if as_json:
            doc = {"exit_code": result.exit_code, "counts": result.counts(),
                   "workers": result.workers, "manifest": str(result.manifest),
                   "jobs": [r.to_json() for r in result.results]}
            sys.stdout.write(json.dumps(doc) + "\n")
        else:
            width = max(len(r.name) for r in result.results)
            lines = [f"{r.name:<{width}}  {r.status:<10}  {r.exit_code:>3}  "
                     f"{r.duration_s:7.1f} s  {r.message}" for r in result.results]
            counts = ", ".join(f"{n} {s}" for s, n in sorted(result.counts().items()))
            lines.append(f"{len(result.results)} jobs: {counts}; manifest {result.manifest}")
            sys.stdout.write("\n".join(lines) + "\n")
        return result.exit_code

    run_guarded(body)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
