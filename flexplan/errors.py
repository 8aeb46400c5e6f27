"""The one exception tree of flexplan.

The CLI maps each class to an exit code (see ``flexplan.cli``): ``InputError`` -> 2,
``InfeasibleDrapeError`` -> 3, anything else -> 1.
"""

from __future__ import annotations


class FlexplanError(Exception):
    """Base of every error flexplan raises on purpose."""


class InputError(FlexplanError):
    """An input file or value is invalid.

    The message is one line that names the file and the field, e.g.
    ``plies/x.yaml: material.EI: must be > 0 N m^2, got -1``.
    """

    def __init__(self, message: str, *, file: str | None = None, field: str | None = None):
        self.file = file
        self.field = field
        parts = [p for p in (file, field) if p]
        super().__init__(": ".join([*parts, message]) if parts else message)


class GeometryError(InputError):
    """A geometric set-up cannot be built (net leaves the mold, point off the domain, ...)."""


class CableError(FlexplanError):
    """A cable cannot be hung (chord longer than its fabric, no length solution)."""


class SolverError(FlexplanError):
    """A numerical solver did not converge where it had to."""


class InfeasibleDrapeError(FlexplanError):
    """No drape meeting the quality criteria was found (exit code 3)."""


class TrajectoryError(FlexplanError):
    """A time-parametrized stream failed its independent verification."""


#: Exit codes of the command line (``flexplan.cli`` documents them; tests keep both in step).
EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_INFEASIBLE = 3
EXIT_INTERRUPTED = 130


def exit_code_for(exc: BaseException) -> int:
    """The documented exit code of an exception: 2 input, 3 infeasible, 130 interrupt, else 1."""
    if isinstance(exc, InputError):
        return EXIT_INPUT
    if isinstance(exc, InfeasibleDrapeError):
        return EXIT_INFEASIBLE
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    return EXIT_INTERNAL
