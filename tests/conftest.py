"""Test-suite switches.

``deep`` tests are the long ones: the randomized sweeps (thousands of polylines, hundreds
of random kits, two thousand mutated input files) and the optimized 3D reference drapes
(Example 1, paper Fig. 17: ~3 min on a fast 2-core machine, ~8 on a slow one). They are
skipped unless ``FLEXPLAN_DEEP=1``: the default suite already runs a few hundred cases of
each kind and the 2D reference drape, and CI must stay well under 15 minutes on a slow
2-core machine.
"""

from __future__ import annotations

import os

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("FLEXPLAN_DEEP") == "1":
        return
    skip = pytest.mark.skip(reason="deep (long) test: set FLEXPLAN_DEEP=1 to run it")
    for item in items:
        if "deep" in item.keywords:
            item.add_marker(skip)
