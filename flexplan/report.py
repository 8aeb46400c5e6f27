"""``flexplan report``: one self-contained HTML page for a plan output folder.

The page embeds its figures as base64 PNG data URIs and its style inline; it references
nothing outside itself (no CDN, fonts, scripts or links), so it opens offline and can be
mailed as one file. Sections: status and quality, warnings and back-tracking events,
figures, grippers, per-iteration diagnostics, trajectory, settings, input files.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path
from typing import Any

from flexplan.errors import InputError
from flexplan.plots.folder import PlanFolder

#: Name of the page inside the output folder.
REPORT_NAME = "report.html"
#: Input files larger than this are listed but not copied into the page [bytes].
MAX_EMBEDDED_INPUT = 200_000

_CSS = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;
 color:#1d1d1f;background:#fafafa}
main{max-width:1400px;margin:0 auto;padding:16px 28px 48px}
h1{font-size:22px;margin:8px 0 4px}h2{font-size:17px;margin:28px 0 8px;
 border-bottom:1px solid #ddd;padding-bottom:3px}
.status{display:inline-block;padding:2px 10px;border-radius:10px;color:#fff;
 font-weight:600;font-size:13px;vertical-align:middle}
.ok{background:#2e7d32}.infeasible{background:#c62828}
.muted{color:#666}.warn{color:#b45309}
table{border-collapse:collapse;font-size:12.5px;margin:4px 0 10px;background:#fff}
th,td{border:1px solid #ddd;padding:2px 7px;text-align:right;white-space:nowrap}
th{background:#f0f0f0}td.l,th.l{text-align:left}
tr.bad td{background:#fdecea}tr.event td{background:#fff4e5}
.scroll{max-height:460px;overflow:auto;display:inline-block;border:1px solid #ddd}
.scroll table{margin:0}
figure{margin:12px 0 22px;background:#fff;border:1px solid #e3e3e3;padding:8px;
 display:inline-block;max-width:100%}
figure img{max-width:100%;height:auto;display:block}
figcaption{font-size:12.5px;color:#444;max-width:1100px;margin-top:6px}
pre{background:#fff;border:1px solid #ddd;padding:8px;font-size:12px;overflow:auto;
 max-height:420px}
nav a{margin-right:12px;color:#1565c0;text-decoration:none}
ul{margin:4px 0}
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _num(value: Any, scale: float = 1.0, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float):
        v = float(value) * scale
        if not math.isfinite(v):
            return "-"
        if v == int(v) and abs(v) < 1e6 and scale == 1.0 and isinstance(value, int):
            return str(int(v))
        return f"{v:.{digits}f}" if abs(v) >= 10 ** (-digits) or v == 0 else f"{v:.3g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_num(v, scale, digits) for v in value) + "]"
    return _e(value)


def _table(header: list[str], rows: list[list[str]], *, left: int = 1,
           classes: list[str] | None = None) -> str:
    """An HTML table; cells are already HTML; the first ``left`` columns align left."""
    th = "".join(f'<th class="l">{h}</th>' if i < left else f"<th>{h}</th>"
                 for i, h in enumerate(header))
    body = []
    for n, row in enumerate(rows):
        cls = f' class="{classes[n]}"' if classes and classes[n] else ""
        tds = "".join(f'<td class="l">{c}</td>' if i < left else f"<td>{c}</td>"
                      for i, c in enumerate(row))
        body.append(f"<tr{cls}>{tds}</tr>")
    return f"<table><thead><tr>{th}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _kv(pairs: list[tuple[str, str]]) -> str:
    return _table(["", ""], [[_e(k), v] for k, v in pairs])


def png_data_uri(path: Path) -> str:
    """``data:image/png;base64,...`` of a PNG file."""
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _header(folder: PlanFolder) -> str:
    p, t = folder.plan, folder.targets
    status = p.get("status", "?")
    name = " / ".join(v for v in (t.get("mold"), t.get("ply")) if v) or folder.path.name
    reason = f' <span class="muted">{_e(p["reason"])}</span>' if p.get("reason") else ""
    return (f"<h1>flexplan report: {_e(name)}</h1>"
            f'<p><span class="status {_e(status)}">{_e(status)}</span>{reason}</p>'
            f'<p class="muted">strategy {_e(p.get("strategy", "?"))} · flexplan '
            f'{_e(p.get("flexplan_version", "?"))} · seed gripper '
            f'{_e(p.get("seed_gripper") or "-")} · folder {_e(folder.path)}</p>')


def _quality(folder: PlanFolder) -> str:
    q = folder.plan.get("quality") or {}
    traj = folder.plan.get("trajectory") or {}
    timing = folder.plan.get("timing") or {}
    pairs = [
        ("max target error [mm]", _num(q.get("max_target_error_m"), 1e3, 2)),
        ("max contact segments", _num(q.get("max_contact_segments"))),
        ("max bridging gap [mm]", _num(q.get("max_bridging_gap_m"), 1e3, 2)),
        ("max penetration [mm]", _num(q.get("max_penetration_m"), 1e3, 2)),
        ("max gripper tilt [deg]", _num(q.get("max_tilt_deg"), 1.0, 1)),
        ("iterations", _num(q.get("iterations"))),
        ("drape duration [s]", _num(traj.get("duration_s"), 1.0, 2)),
        ("planning time [s]", _num(timing.get("total_s"), 1.0, 2)),
    ]
    return "<h2 id=quality>Quality</h2>" + _kv(pairs)


def _warnings(folder: PlanFolder) -> str:
    plan = folder.plan
    items = [f"quality: {_e(f)}" for f in (plan.get("quality") or {}).get("failures", [])]
    items += [f"targets: {_e(w)}" for w in folder.targets.get("warnings", [])]
    items += [f"report: {_e(n)}" for n in folder.notes]
    second = (plan.get("diagnostics") or {}).get("first_second_segment")
    if second:
        spans = []
        for seg in second.get("segments", []):
            b = seg.get("bounds_m") or []
            if len(b) == 2:
                spans.append(f"x [{b[0][0] * 1e3:.1f}, {b[1][0] * 1e3:.1f}] mm"
                             + ("" if folder.is_2d else
                                f", y [{b[0][1] * 1e3:.1f}, {b[1][1] * 1e3:.1f}] mm"))
        items.append(f"a second contact segment first appeared at iteration "
                     f"{_e(second.get('iteration'))}: " + "; ".join(spans))
    out = "<h2 id=warnings>Warnings and back-tracking</h2>"
    out += ("<ul>" + "".join(f'<li class="warn">{i}</li>' for i in items) + "</ul>"
            if items else '<p class="muted">none</p>')
    events = (plan.get("diagnostics") or {}).get("recovery_events") or []
    if events:
        rows = [[_num(e.get("k")), _e(e.get("kind", "")), _num(e.get("back_to")),
                 _e(e.get("detail", "")),
                 _e(json.dumps(e.get("changes"), sort_keys=True) if e.get("changes") else "")]
                for e in events]
        out += "<p>Recovery (back-tracking) events:</p>" + _table(
            ["iteration", "kind", "back to", "detail", "changed settings"], rows, left=2)
    else:
        out += '<p class="muted">no recovery (back-tracking) events</p>'
    return out


def _figures(figures: list[Any]) -> str:
    out = ["<h2 id=figures>Figures</h2>"]
    if not figures:
        out.append('<p class="muted">no figures</p>')
    for f in figures:
        w, h = f.size_px
        out.append(f'<figure><img src="{png_data_uri(f.path)}" width="{w}" height="{h}" '
                   f'alt="{_e(f.kind)}"><figcaption><b>{_e(f.path.name)}</b>: '
                   f"{_e(f.caption)}</figcaption></figure>")
    return "\n".join(out)


def _grippers(folder: PlanFolder) -> str:
    rows = [[_e(g["id"]), _num(g.get("index")), _num(g.get("start"), 1e3, 1),
             _num(g.get("target"), 1e3, 1), _num(g.get("final"), 1e3, 1),
             _num(g.get("target_error_m"), 1e3, 2)] for g in folder.plan["grippers"]]
    return ("<h2 id=grippers>Grippers</h2>" + _table(
        ["id", "(i, j)", "start [mm]", "target [mm]", "final [mm]", "error [mm]"], rows,
        left=2))


def _iterations(folder: PlanFolder) -> str:
    diag = {d["k"]: d for d in (folder.plan.get("diagnostics") or {}).get("iterations") or []}
    event_ks = {e.get("k") for e in (folder.plan.get("diagnostics") or {}).get(
        "recovery_events") or []}
    rows, classes = [], []
    for w in folder.waypoints:
        d = diag.get(w["k"], {})
        rows.append([
            _num(w["k"]), _e(w.get("phase", "")), _num(len(w.get("placed", []))),
            _num(w.get("contact_segments")), _num(w.get("fronts")),
            _num(w.get("objective"), 1.0, 4), _num(w.get("front_angle_sum_deg"), 1.0, 2),
            _num(w.get("max_penetration_m"), 1e3, 3), _num(w.get("max_tilt_deg"), 1.0, 1),
            _num(d.get("success")) if d else "", _num(d.get("nit")) if d else "",
            _num(d.get("nfev")) if d else "", _num(d.get("violation")) if d else "",
            _num(d.get("step_m"), 1e3, 3) if d else "", _e(d.get("message", "")),
        ])
        bad = (d and not d.get("success", True)) or (w.get("contact_segments") or 0) > 1
        classes.append("event" if w["k"] in event_ks else ("bad" if bad else ""))
    header = ["k", "phase", "placed", "segments", "fronts", "objective", "front angles [deg]",
              "penetration [mm]", "tilt [deg]", "converged", "nit", "nfev", "violation",
              "step [mm]", "optimizer message"]
    note = ('<p class="muted">One row per waypoint (k = 0 is the start). Red: more than one '
            "contact segment or the optimizer did not converge; orange: a recovery event. "
            "Optimizer columns are empty for the linear strategy.</p>")
    return (f"<h2 id=iterations>Per-iteration diagnostics</h2>{note}<div class=scroll>"
            f"{_table(header, rows, left=2, classes=classes)}</div>")


def _trajectory(folder: PlanFolder) -> str:
    traj = folder.plan.get("trajectory")
    out = "<h2 id=trajectory>Trajectory</h2>"
    if not traj:
        return out + '<p class="muted">none: the plan is infeasible, no setpoints written</p>'
    limits = traj.get("limits") or {}
    pairs = [("mode", _e(traj.get("mode"))), ("rate [Hz]", _num(traj.get("rate_hz"))),
             ("duration [s]", _num(traj.get("duration_s"), 1.0, 3)),
             ("duration lower bound [s]", _num(traj.get("duration_lower_bound_s"), 1.0, 3)),
             ("duration / bound", _num(traj.get("duration_ratio"), 1.0, 3)),
             ("exact v/a polyline traversal [s]",
              _num(traj.get("polyline_traversal_s"), 1.0, 3)),
             ("samples", _num(traj.get("samples")))]
    pairs += [(f"{k} [x, y, z]", _num(v)) for k, v in limits.items()]
    return out + _kv(pairs)


def _settings(folder: PlanFolder) -> str:
    settings = folder.plan.get("settings") or {}
    out = ["<h2 id=settings>Settings</h2>"]
    initial = settings.get("optimization_initial")
    for group, values in settings.items():
        if not isinstance(values, dict):
            continue
        if group == "optimization_initial" and values == settings.get("optimization"):
            continue
        rows = []
        for k, v in values.items():
            changed = group == "optimization" and initial and initial.get(k) != v
            note = f' <span class="warn">(was {_num(initial.get(k))})</span>' if changed else ""
            rows.append([_e(k), _num(v, 1.0, 6) + note])
        out.append(f"<h3>{_e(group)}</h3>" + _table(["setting", "value"], rows))
    return "\n".join(out)


def _inputs(folder: PlanFolder) -> str:
    plan = folder.plan
    out = ["<h2 id=inputs>Input files</h2>",
           f'<p class="muted">input sha256 {_e(plan.get("input_sha256", "-"))}</p>']
    rows = []
    for role, name in (plan.get("inputs") or {}).items():
        found = folder.input_paths.get(role)
        rows.append([_e(role), _e(name), _e(found) if found else '<span class="warn">'
                     "not found</span>"])
    out.append(_table(["role", "as given", "read from"], rows, left=3))
    for role, path in folder.input_paths.items():
        try:
            data = path.read_bytes()
        except OSError:
            continue
        if len(data) > MAX_EMBEDDED_INPUT:
            continue
        out.append(f"<details><summary>{_e(role)}: {_e(path.name)}</summary>"
                   f"<pre>{_e(data.decode('utf-8', errors='replace'))}</pre></details>")
    return "\n".join(out)


def build_html(folder: PlanFolder, figures: list[Any]) -> str:
    """The report page for a folder and its figures (``FigureFile``s); pure text."""
    nav = "".join(f'<a href="#{a}">{t}</a>' for a, t in (
        ("quality", "quality"), ("warnings", "warnings"), ("figures", "figures"),
        ("grippers", "grippers"), ("iterations", "iterations"),
        ("trajectory", "trajectory"), ("settings", "settings"), ("inputs", "inputs")))
    title = _e(" / ".join(v for v in (folder.targets.get("mold"), folder.targets.get("ply"))
                          if v) or folder.path.name)
    parts = [_header(folder), f"<nav>{nav}</nav>", _quality(folder), _warnings(folder),
             _figures(figures), _grippers(folder), _iterations(folder), _trajectory(folder),
             _settings(folder), _inputs(folder)]
    return ("<!DOCTYPE html>\n<html lang=en><head><meta charset=utf-8>"
            '<meta name=viewport content="width=device-width, initial-scale=1">'
            f"<title>flexplan report: {title}</title><style>{_CSS}</style></head>"
            f"<body><main>\n{chr(10).join(parts)}\n</main></body></html>\n")


def write_report(outdir: str | Path, iterations: list[int] | None = None, *,
                 output: str | Path | None = None, color_by: str = "height",
                 mold: str | None = None, ply: str | None = None,
                 settings: str | None = None) -> Path:
    """Draw the figures of a plan folder and write the report page; return its path.

    The page goes to ``output`` (default ``outdir/report.html``); the figures also stay
    in ``outdir/figures/``.
    """
    from flexplan.plots import draw_figures, load_folder, require_matplotlib

    require_matplotlib()
    folder = load_folder(outdir, mold=mold, ply=ply, settings=settings)
    path = Path(output) if output is not None else folder.path / REPORT_NAME
    if not path.parent.is_dir():  # fail before the figures are drawn
        raise InputError("cannot write (no such folder)", file=str(path))
    figures = draw_figures(folder, iterations, color_by=color_by)
    tmp = path.with_name(f".{path.name}.partial")
    try:
        tmp.write_text(build_html(folder, figures), encoding="utf-8")
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write ({exc.strerror or exc})", file=str(path)) from None
    return path
