"""Time parametrization: synchronized, jerk-limited setpoint streams (DESIGN.md §8).

``parametrize`` turns the planner's waypoints into a ``Stream`` at the controller rate,
``verify_stream`` checks a stream independently of how it was made, and
``duration_lower_bound`` says how far from time-optimal a stream is.
"""

from flexplan.timing.bounds import bound_ratio, duration_lower_bound, polyline_traversal_time
from flexplan.timing.limits import MotionLimits
from flexplan.timing.parametrize import MODES, MoldLike, Stream, TimingStats, parametrize
from flexplan.timing.verify import Failure, VerificationReport, verify_stream

__all__ = [
    "MODES",
    "Failure",
    "MoldLike",
    "MotionLimits",
    "Stream",
    "TimingStats",
    "VerificationReport",
    "bound_ratio",
    "duration_lower_bound",
    "parametrize",
    "polyline_traversal_time",
    "verify_stream",
]
