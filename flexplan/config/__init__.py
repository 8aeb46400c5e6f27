"""Input layer: YAML files in, validated pydantic models out, core objects built from them.

Only this package and the CLI import pydantic and yaml.
"""

from flexplan.config.loader import load_mold, load_ply, load_problem, load_settings, read_yaml
from flexplan.config.models import MoldFile, PlyFile, SettingsFile

__all__ = [
    "MoldFile",
    "PlyFile",
    "SettingsFile",
    "load_mold",
    "load_ply",
    "load_problem",
    "load_settings",
    "read_yaml",
]
