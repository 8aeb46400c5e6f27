"""Test-suite switches.

``deep`` tests are the long randomized sweeps (thousands of polylines, hundreds of random
kits, two thousand mutated input files). They are skipped unless ``FLEXPLAN_DEEP=1``: the
default suite already runs a few hundred cases of each kind, and CI must stay well under
15 minutes on a slow 2-core machine.
"""

from __future__ import annotations

import os

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("FLEXPLAN_DEEP") == "1":
        return
    skip = pytest.mark.skip(reason="deep randomized sweep: set FLEXPLAN_DEEP=1 to run it")
    for item in items:
        if "deep" in item.keywords:
            item.add_marker(skip)
