"""The input layer: shipped files, explicit targets, the JSON Schema, presets and overrides.

Published numbers come from Krogh, Sherwood & Jakobsen (2019), Adv. Manuf. Polym. Compos.
Sci. 5(4) 234-249: Table 2 (common optimization settings), Table 3 (2D example, Fig. 15),
Table 4 (3D examples, Figs. 17-18), Eq. (8) and Table A.1 (3D mold and target points).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from flexplan.cli import app
from flexplan.config import load_mold, load_ply, load_problem
from flexplan.config.models import MoldFile, PlyFile, SettingsFile
from flexplan.drape.settings import DrapeSettings, preset
from flexplan.errors import InputError
from flexplan.targets import compute_targets

ROOT = Path(__file__).resolve().parent.parent
MOLDS = ROOT / "molds"
PLIES = ROOT / "plies"

#: Which mold every shipped ply belongs to (a new ply must be added here).
KITS = {
    "krogh2019-2d": "krogh2019-2d",
    "krogh2019-ex1": "krogh2019-3d",
    "krogh2019-ex2": "krogh2019-3d",
    "krogh2019-validation": "flat-parallelogram",
    "dome-3x3": "dome",
    "dome-4x4": "dome",
    "gentle-6x4": "gentle",
    "gentle-3x2": "gentle",
    "saddle-3x2": "saddle",
}

#: Paper Table A.1: target (i, j) -> [x, y, z] [m] of 3D Examples 1 and 2.
TABLE_A1 = {
    1: {"g1_1": [0.1477, 0.0522, 0.1832], "g2_1": [0.2948, 0.0522, 0.1577],
        "g1_2": [0.1502, 0.1992, 0.1707], "g2_2": [0.2961, 0.1984, 0.1357]},
    2: {"g1_1": [0.0956, 0.0504, 0.1755], "g2_1": [0.2440, 0.0528, 0.1720],
        "g1_2": [0.1081, 0.1967, 0.1800], "g2_2": [0.2539, 0.1979, 0.1450],
        "g3_1": [0.3877, 0.0608, 0.1303], "g3_2": [0.4017, 0.2084, 0.1270]},
}


def _yaml(path: Path) -> dict[str, Any]:
    return yaml.safe_load(path.read_text(encoding="utf-8"))


def _write(path: Path, doc: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


# --------------------------------------------------------------------------- shipped files


@pytest.mark.parametrize("path", sorted(MOLDS.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_mold_loads(path: Path) -> None:
    name, _, model, surface = load_mold(path)
    assert name == str(path)
    assert model.name == path.stem
    assert surface.dim == (2 if model.surface.domain.y is None else 3)


@pytest.mark.parametrize("path", sorted(PLIES.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_ply_loads_with_its_mold(path: Path) -> None:
    assert path.stem in KITS, f"add {path.name} to KITS"
    _, _, model = load_ply(path)
    assert model.name == path.stem
    problem = load_problem(MOLDS / f"{KITS[path.stem]}.yaml", path)
    assert problem.ply.is_2d == (problem.surface.dim == 2)
    assert problem.sources == {"mold": str(MOLDS / f"{KITS[path.stem]}.yaml"),
                               "ply": str(path)}
    assert re.fullmatch(r"[0-9a-f]{64}", problem.input_sha256)


def test_every_kit_mold_exists() -> None:
    assert {f"{m}.yaml" for m in KITS.values()} <= {p.name for p in MOLDS.glob("*.yaml")}


def test_3d_mold_is_eq8_plus_offset() -> None:
    """Paper Eq. (8), with the +0.0815 m that Table A.1's z values imply (DESIGN.md §3)."""
    _, _, _, surface = load_mold(MOLDS / "krogh2019-3d.yaml")
    eq8 = {(1, 0): 1.004, (0, 1): 1.089, (2, 0): -3.667, (1, 1): -4.4, (0, 2): -3.75,
           (3, 0): 3.086, (2, 1): 8.889, (0, 3): 4.321, (0, 0): 0.0815}
    assert surface.terms == eq8  # type: ignore[attr-defined]


# --------------------------------------------------------------------------- explicit targets


def test_validation_ply_explicit_targets_exact() -> None:
    """The explicit targets of the Sec. 5.2 ply come back bit for bit."""
    ply = PLIES / "krogh2019-validation.yaml"
    want = _yaml(ply)["targets"]["points"]
    problem = load_problem(MOLDS / "flat-parallelogram.yaml", ply)
    t = compute_targets(problem)
    assert t.net is None
    assert {gid: t.points[k].tolist() for k, gid in enumerate(t.ids)} == want


def test_validation_ply_is_a_20_degree_parallelogram() -> None:
    """Paper Sec. 5.2: the flat mold's parallelogram has a mold shear angle of 20 deg."""
    problem = load_problem(MOLDS / "flat-parallelogram.yaml", PLIES / "krogh2019-validation.yaml")
    t = compute_targets(problem)
    np.testing.assert_allclose(np.degrees(t.cell_shear), 20.0, atol=1e-3)


@pytest.mark.parametrize("example", [1, 2])
def test_table_a1_as_explicit_targets_exact(tmp_path: Path, example: int) -> None:
    """Paper Table A.1 given as explicit (CAD) targets reproduces exactly."""
    ply = PLIES / f"krogh2019-ex{example}.yaml"
    doc = _yaml(ply)
    doc["targets"] = {"method": "explicit", "points": TABLE_A1[example]}
    problem = load_problem(MOLDS / "krogh2019-3d.yaml", _write(tmp_path / ply.name, doc))
    t = compute_targets(problem)
    assert {gid: t.points[k].tolist() for k, gid in enumerate(t.ids)} == TABLE_A1[example]


# --------------------------------------------------------------------------- JSON Schema

#: Unit symbols allowed inside a description's brackets, e.g. [m], [N m^2], [1/m], [deg].
UNIT_TOKENS = {"m", "N", "s", "Hz", "deg", "rad", "kg", "degree"}
_BRACKET = re.compile(r"\[([^\]]*)\]")


def has_unit(description: str) -> bool:
    """True when ``description`` holds a bracketed unit: ``[-]`` or unit symbols."""
    for content in _BRACKET.findall(description):
        tokens = re.split(r"[\s^/*()\-0-9.]+", content.strip())
        tokens = [t for t in tokens if t]
        if content.strip() == "-" or (tokens and set(tokens) <= UNIT_TOKENS):
            return True
    return False


def test_has_unit_helper() -> None:
    for good in ["[m]", "x [N/m]", "[deg]", "[-]", "[Hz]", "[s]", "[N m^2]", "[m/s^2]",
                 "[1/m]", "[m^(1-degree)]", "[x, y, z] [m/s]"]:
        assert has_unit(good), good
    for bad in ["iteration budget", "[x, y, z]", "[x_min, x_max]", "[u, v]", "metres"]:
        assert not has_unit(bad), bad


def _schemas() -> dict[str, dict[str, Any]]:
    runner = CliRunner()
    out: dict[str, dict[str, Any]] = {}
    for kind in ("mold", "ply", "settings"):
        result = runner.invoke(app, ["schema", kind])
        assert result.exit_code == 0, result.stderr
        out[kind] = json.loads(result.stdout)
    return out


def _resolve(schema: dict[str, Any], root: dict[str, Any]) -> dict[str, Any]:
    ref = schema.get("$ref")
    if ref is None:
        return schema
    assert ref.startswith("#/$defs/"), ref
    return root["$defs"][ref.removeprefix("#/$defs/")]


def _variants(schema: dict[str, Any], root: dict[str, Any]) -> list[dict[str, Any]]:
    schema = _resolve(schema, root)
    if "anyOf" in schema:
        return [v for s in schema["anyOf"] for v in _variants(s, root)]
    return [schema]


def _is_numeric(schema: dict[str, Any], root: dict[str, Any]) -> bool:
    for v in _variants(schema, root):
        t = v.get("type")
        if t in ("number", "integer"):
            return True
        if t == "array" and _is_numeric(v.get("items", {}), root):
            return True
        extra = v.get("additionalProperties")
        if t == "object" and "properties" not in v and isinstance(extra, dict) and (
                _is_numeric(extra, root)):
            return True
    return False


def _models(root: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    return [("(top)", root), *root.get("$defs", {}).items()]


def test_schema_command_prints_all_three() -> None:
    result = CliRunner().invoke(app, ["schema"])
    assert result.exit_code == 0
    doc = json.loads(result.stdout)
    assert doc == _schemas()
    assert doc["mold"] == MoldFile.model_json_schema()
    assert doc["ply"] == PlyFile.model_json_schema()
    assert doc["settings"] == SettingsFile.model_json_schema()


def test_schema_structure() -> None:
    """Each is an object schema, closed (extra="forbid"), every $ref resolves."""
    for kind, root in _schemas().items():
        assert root["type"] == "object", kind
        refs = re.findall(r'"\$ref": "([^"]+)"', json.dumps(root))
        for ref in refs:
            assert ref.removeprefix("#/$defs/") in root.get("$defs", {}), (kind, ref)
        for name, model in _models(root):
            assert model.get("additionalProperties") is False, (kind, name)
            assert model.get("description"), (kind, name)


def test_schema_numeric_fields_name_their_units() -> None:
    """Every numeric leaf field's description carries a unit in brackets ([m], [-], ...)."""
    missing = []
    for kind, root in _schemas().items():
        for name, model in _models(root):
            for field, prop in model.get("properties", {}).items():
                if _is_numeric(prop, root) and not has_unit(prop.get("description", "")):
                    missing.append(f"{kind}: {name}.{field}: {prop.get('description')!r}")
    assert missing == []


def _validate(value: Any, schema: dict[str, Any], root: dict[str, Any], path: str) -> None:
    """A small JSON Schema validator for the keywords pydantic emits here."""
    schema = _resolve(schema, root)
    if "anyOf" in schema:
        errors = []
        for option in schema["anyOf"]:
            try:
                _validate(value, option, root, path)
                return
            except AssertionError as exc:
                errors.append(str(exc))
        raise AssertionError(f"{path}: no anyOf option matches: {errors}")
    kinds = {"object": dict, "array": list, "string": str, "boolean": bool,
             "null": type(None), "integer": int, "number": (int, float)}
    t = schema.get("type")
    if t is not None:
        assert isinstance(value, kinds[t]) and not (t in ("integer", "number")
                                                   and isinstance(value, bool)), (path, t)
    if "const" in schema:
        assert value == schema["const"], path
    if "enum" in schema:
        assert value in schema["enum"], path
    if "minimum" in schema:
        assert value >= schema["minimum"], path
    if "exclusiveMinimum" in schema:
        assert value > schema["exclusiveMinimum"], path
    if "maximum" in schema:
        assert value <= schema["maximum"], path
    if "exclusiveMaximum" in schema:
        assert value < schema["exclusiveMaximum"], path
    if t == "array":
        assert schema.get("minItems", 0) <= len(value) <= schema.get("maxItems", 10**9), path
        for k, item in enumerate(value):
            _validate(item, schema.get("items", {}), root, f"{path}[{k}]")
    if t == "object":
        props = schema.get("properties", {})
        for req in schema.get("required", []):
            assert req in value, f"{path}.{req}: required"
        for key, item in value.items():
            if key in props:
                _validate(item, props[key], root, f"{path}.{key}")
            else:
                extra = schema.get("additionalProperties", True)
                assert extra is not False, f"{path}.{key}: unknown key"
                if isinstance(extra, dict):
                    _validate(item, extra, root, f"{path}.{key}")


@pytest.mark.parametrize("path", [*sorted(MOLDS.glob("*.yaml")), *sorted(PLIES.glob("*.yaml"))],
                         ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_shipped_files_satisfy_the_schema(path: Path) -> None:
    root = _schemas()["mold" if path.parent == MOLDS else "ply"]
    _validate(_yaml(path), root, root, path.name)


def test_schema_rejects_an_unknown_key() -> None:
    root = _schemas()["mold"]
    doc = _yaml(MOLDS / "krogh2019-3d.yaml")
    doc["surface"]["domain"]["z"] = [0.0, 1.0]
    with pytest.raises(AssertionError, match="unknown key"):
        _validate(doc, root, root, "mold")


# --------------------------------------------------------------------------- presets


def _common_table2(s: DrapeSettings) -> None:
    assert s.con_tol == pytest.approx(0.3e-3)
    assert s.grp_tol == pytest.approx(0.35e-3)
    assert s.c_sat_mold == pytest.approx(50e-3)
    assert s.c_max_seg == pytest.approx(0.99)
    assert s.gamma == pytest.approx(math.radians(35.0))


def test_paper_2d_preset_is_table_3() -> None:
    """Paper Table 3 (2D example, Fig. 15): L_tol 10 mm, Delta G +-4 mm, c_dist,mold 0.2,
    c_min,seg 0.93, beta 70 deg; Table 2 (common): ConTol 0.3 mm, GrpTol 0.35 mm,
    c_sat,mold 50 mm, c_max,seg 0.99, gamma 35 deg."""
    s = preset("paper-2d")
    _common_table2(s)
    assert s.L_tol == pytest.approx(10e-3)
    assert s.move_limit == pytest.approx(4e-3)
    assert s.c_dist_mold == pytest.approx(0.2)
    assert s.c_min_seg == pytest.approx(0.93)
    assert s.beta == pytest.approx(math.radians(70.0))


def _table4(s: DrapeSettings) -> None:
    assert s.L_tol == pytest.approx(20e-3)
    assert s.move_limit == pytest.approx(5e-3)
    assert s.c_dist_mold == pytest.approx(0.25)
    assert s.c_min_seg == pytest.approx(0.96)
    # beyond the paper: the spans from a contact front (see DrapeSettings.c_min_front)
    assert s.c_min_front == pytest.approx(0.985)
    assert s.beta == pytest.approx(math.radians(35.0))
    assert s.c_diag_sag == pytest.approx(15e-3)


def test_default_settings_are_tables_2_and_4() -> None:
    """Paper Table 2 (common: ConTol 0.3 mm, GrpTol 0.35 mm, c_sat,mold 50 mm, c_max,seg
    0.99, gamma 35 deg) and Table 4 (3D examples, Figs. 17-18: L_tol 20 mm, Delta G +-5 mm,
    c_dist,mold 0.25, c_min,seg 0.96, beta 35 deg, c_diag,sag 15 mm)."""
    for s in (DrapeSettings(), preset("paper-3d")):
        _common_table2(s)
        _table4(s)


def test_shipped_kits_use_the_papers_tables() -> None:
    """The 2D strip runs with Table 3, the 3D examples with Table 4 (paper Secs. 5.1, 5.3)."""
    two = load_problem(MOLDS / "krogh2019-2d.yaml", PLIES / "krogh2019-2d.yaml").settings
    assert two == preset("paper-2d")
    for ex in ("ex1", "ex2"):
        three = load_problem(MOLDS / "krogh2019-3d.yaml", PLIES / f"krogh2019-{ex}.yaml")
        assert three.settings == DrapeSettings()


@pytest.mark.parametrize(("ply", "mold", "want"), [
    ("krogh2019-2d", "krogh2019-2d", "paper-2d"), ("krogh2019-ex1", "krogh2019-3d", "paper-3d")])
def test_preset_defaults_by_problem(tmp_path: Path, ply: str, mold: str, want: str) -> None:
    """Without a preset, a 2D problem gets Table 3 and a 3D problem Table 4."""
    doc = _yaml(PLIES / f"{ply}.yaml")
    doc.pop("optimization", None)
    problem = load_problem(MOLDS / f"{mold}.yaml", _write(tmp_path / "p.yaml", doc))
    assert problem.settings == preset(want)


# --------------------------------------------------------------------------- overrides


def _override_problem(tmp_path: Path, settings: dict[str, Any] | None):
    doc = _yaml(PLIES / "krogh2019-ex1.yaml")
    doc["optimization"] = {"preset": "paper-3d", "beta_deg": 50.0, "L_tol": 0.015,
                           "c_diag_sag": 0.01}
    doc["quality"] = {"max_target_error": 0.003, "max_bridging_gap": 0.004}
    doc["motion"] = {"rate_hz": 100.0, "v_max": [0.1, 0.1, 0.05]}
    ply = _write(tmp_path / "ply.yaml", doc)
    extra = _write(tmp_path / "settings.yaml", settings) if settings is not None else None
    return load_problem(MOLDS / "krogh2019-3d.yaml", ply, extra)


def test_ply_overrides_the_preset(tmp_path: Path) -> None:
    p = _override_problem(tmp_path, None)
    assert p.settings.beta == pytest.approx(math.radians(50.0))
    assert p.settings.L_tol == pytest.approx(0.015)
    assert p.settings.c_min_seg == pytest.approx(0.96)  # untouched: Table 4
    assert p.quality.max_target_error == pytest.approx(0.003)
    assert p.quality.max_tilt == pytest.approx(math.radians(40.0))  # grippers.max_tilt_deg
    assert p.limits.rate_hz == pytest.approx(100.0)


def test_settings_file_overrides_the_ply(tmp_path: Path) -> None:
    p = _override_problem(tmp_path, {
        "optimization": {"beta_deg": 40.0, "c_min_seg": 0.95},
        "quality": {"max_target_error": 0.001},
        "motion": {"rate_hz": 500.0},
    })
    assert p.settings.beta == pytest.approx(math.radians(40.0))  # settings file wins
    assert p.settings.c_min_seg == pytest.approx(0.95)
    assert p.settings.L_tol == pytest.approx(0.015)  # the ply's, not overridden
    assert p.settings.c_diag_sag == pytest.approx(0.01)
    assert p.quality.max_target_error == pytest.approx(0.001)
    assert p.quality.max_bridging_gap == pytest.approx(0.004)
    assert p.limits.rate_hz == pytest.approx(500.0)
    np.testing.assert_allclose(p.limits.v_max, [0.1, 0.1, 0.05])
    assert "settings" in p.sources


def test_the_step_method_is_auto_unless_asked(tmp_path: Path) -> None:
    assert _override_problem(tmp_path, None).settings.step_method == "auto"
    for method in ("slsqp", "linearized", "auto"):
        p = _override_problem(tmp_path, {"optimization": {"step_method": method}})
        assert p.settings.step_method == method


def test_the_approach_leads_unless_switched_off(tmp_path: Path) -> None:
    assert _override_problem(tmp_path, None).settings.approach_leads is True
    p = _override_problem(tmp_path, {"optimization": {"approach_leads": False}})
    assert p.settings.approach_leads is False


def test_a_linearized_step_takes_eight_rounds_unless_asked(tmp_path: Path) -> None:
    assert _override_problem(tmp_path, None).settings.linear_rounds == 8
    p = _override_problem(tmp_path, {"optimization": {"linear_rounds": 12}})
    assert p.settings.linear_rounds == 12


def test_settings_file_preset_switch_keeps_explicit_values(tmp_path: Path) -> None:
    """A settings-file preset replaces the ply's; values set explicitly still apply."""
    p = _override_problem(tmp_path, {"optimization": {"preset": "paper-2d"}})
    assert p.settings.move_limit == pytest.approx(4e-3)  # Table 3
    assert p.settings.c_min_seg == pytest.approx(0.93)
    assert p.settings.beta == pytest.approx(math.radians(50.0))  # the ply's override


def test_settings_file_changes_the_input_hash(tmp_path: Path) -> None:
    a = _override_problem(tmp_path, None).input_sha256
    b = _override_problem(tmp_path, {"optimization": {"beta_deg": 40.0}}).input_sha256
    c = _override_problem(tmp_path, {"optimization": {"beta_deg": 40.0}}).input_sha256
    assert a != b == c


def test_empty_settings_file_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text("# nothing\n")
    with pytest.raises(InputError, match=r"s\.yaml: file has no content"):
        load_problem(MOLDS / "krogh2019-3d.yaml", PLIES / "krogh2019-ex1.yaml",
                     tmp_path / "s.yaml")


@pytest.mark.parametrize(("section", "value", "field"), [
    ("optimization", {"gamma_deg": 0}, "optimization.gamma_deg"),
    ("optimization", {"move_limit": -0.001}, "optimization.move_limit"),
    ("quality", {"max_contact_segments": 0}, "quality.max_contact_segments"),
    ("motion", {"a_max": [0.25, 0.25, float("nan")]}, "motion.a_max[2]"),
    ("motion", {"mode": "jump"}, "motion.mode"),
    ("optimization", {"step_method": "newton"}, "optimization.step_method"),
    ("optimization", {"linear_rounds": 0}, "optimization.linear_rounds"),
    ("optimization", {"linear_rounds": 2.5}, "optimization.linear_rounds"),
])
def test_settings_file_field_errors(tmp_path: Path, section: str, value: Any,
                                    field: str) -> None:
    path = _write(tmp_path / "s.yaml", {section: value})
    with pytest.raises(InputError) as info:
        load_problem(MOLDS / "krogh2019-3d.yaml", PLIES / "krogh2019-ex1.yaml", path)
    assert str(info.value).startswith(f"{path}: {field}: ")
    assert info.value.file == str(path)
    assert "\n" not in str(info.value)


def test_origin_on_the_ply_edge_survives_round_off(tmp_path: Path) -> None:
    """The ply corner as origin: the extent edge -(0.35 - 0.3) / 2 = -0.024999999999999994
    must not reject the origin -0.025 given in the file (found by tests/test_properties)."""
    doc = _yaml(PLIES / "dome-3x3.yaml")
    doc["targets"].update({"origin": [-0.025, -0.025], "at": [0.13, 0.13]})
    problem = load_problem(MOLDS / "dome.yaml", _write(tmp_path / "p.yaml", doc))
    u0, _, v0, _ = problem.ply.extent
    assert problem.targets.origin_uv == (u0, v0)
    t = compute_targets(problem)
    assert t.net is not None
    np.testing.assert_allclose(t.net.nodes[0, 0, :2], [0.13, 0.13], atol=1e-12)
