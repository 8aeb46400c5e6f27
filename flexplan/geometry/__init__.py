"""Mold surfaces and the kinematic (fishnet) mapping."""

from flexplan.geometry.fishnet import GENERATORS, EdgeLengths, Fishnet, drape_net, gripper_targets
from flexplan.geometry.polynomial import PolynomialSurface, parse_monomial
from flexplan.geometry.surface import Surface

__all__ = [
    "GENERATORS",
    "EdgeLengths",
    "Fishnet",
    "PolynomialSurface",
    "Surface",
    "drape_net",
    "gripper_targets",
    "parse_monomial",
]
