"""Whether the compiled kernels answer: the cable model's (``flexplan/cable/_cbeam.c``),
the drape constraints' (``flexplan/drape/_cdrape.c``) and the mold polynomial's
(``flexplan/geometry/_cpoly.c``), each wherever it is built, unless the environment
variable ``FLEXPLAN_COMPILED`` is ``0`` (or ``false``, ``no``, ``off``; read at import by
each user). A module of its own so that the geometry layer reads the same switch as the
cable and drape layers without importing them."""

from __future__ import annotations

import os

_SWITCHED_OFF = ("0", "false", "no", "off")


def compiled_allowed() -> bool:
    """Whether ``FLEXPLAN_COMPILED`` leaves the compiled kernels on."""
    return os.environ.get("FLEXPLAN_COMPILED", "1").strip().lower() not in _SWITCHED_OFF
