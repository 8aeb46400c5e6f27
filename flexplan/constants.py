"""Named numerical tolerances, each with where its value comes from."""

from __future__ import annotations

#: Relative tolerance on a fabric length when a chord is compared with it [-].
#: Woven prepreg is practically inextensible (DESIGN.md §1); 1e-9 only absorbs round-off.
LENGTH_RTOL = 1e-9

#: Slack [m] allowed when checking that a point lies inside a surface's domain.
#: 1 µm: far below any gripper or mold tolerance of the paper (0.3 mm, Table 2).
DOMAIN_TOL = 1e-6

#: Newton iterations for the closest point of a surface; converges quadratically from
#: the vertical projection on the low-curvature molds of the paper (|k| < 25 m^-2).
PROJECTION_ITERATIONS = 12

# -- time parametrization (flexplan.timing) ----------------------------------------------

#: Relative margin by which ``parametrize`` shrinks every v/a/j limit before planning [-].
#: Absorbs Ruckig's own tolerances (its position precision is 1e-8 of the planned unit; the
#: end-point correction of a profile rescales it by at most 1e-7) so that the stream meets the
#: limits exactly, and keeps target velocities strictly inside +-v_max, which Ruckig 0.19
#: rejects when a value lands exactly on the limit after rounding.
TIMING_LIMIT_MARGIN = 1e-6

#: Consecutive waypoints closer than this in every coordinate are one waypoint [m]; the
#: second one is then reached within this distance. Round-off on metre-scale coordinates
#: is 1e-16 m; any real motion of the optimizer is far larger than 1e-12 m.
DUPLICATE_WAYPOINT_TOL = 1e-12

#: How far a sample of a straight-mode stream may lie off its waypoint segment [m]. The
#: samples are exactly on the segment by construction; 1e-9 m leaves room for the float
#: round-off of p0 + s (p1 - p0) and for a setpoint file's last printed digit. Blended mode
#: also treats waypoints this close to a chord (every gripper) as collinear.
STRAIGHT_PATH_TOL = 1e-9

#: Default deviation tolerance of the blended mode [m]: 0.2 mm (issue 5), below the 0.3 mm
#: gripper placement tolerance of Krogh et al. (2019), Table 2.
BLEND_DEVIATION_TOL = 2e-4

#: Fraction of the deviation tolerance that the blended planner may use [-]; the rest
#: covers the float round-off of the analytic corner-deviation bound.
BLEND_TOL_FRACTION = 0.999

#: Rounding of a stored setpoint position [m]: half a unit of the 12th decimal in metres,
#: the resolution the setpoint files are written with (``%.12f``; also above the float64
#: resolution of 2.2e-16 m on a 1 m coordinate). The verifier's finite-difference tolerances
#: follow from it: 2 e / dt on velocity, 4 e / dt^2 on acceleration, 8 e / dt^3 on jerk
#: (6.3e-5 m/s^3 at 250 Hz, 2.5e-5 of the default jerk limit).
SETPOINT_POSITION_ROUNDING = 5e-13

#: Relative slack on every limit in the verifier [-]: the planner's own margin
#: (``TIMING_LIMIT_MARGIN``) is the only intended use of it.
VERIFY_LIMIT_RTOL = 1e-6

#: Allowed jitter of a sample time against i / rate_hz [s]: float round-off of times up to
#: hours at 250 Hz is 1e-12 s; a real time-base error is a multiple of the period (4 ms).
TIME_BASE_TOL = 1e-9

#: How far a gripper may be below the mold before the verifier reports it [m]. 1 µm, as
#: ``DOMAIN_TOL``: far below the paper's 0.3 mm tolerances, above the round-off of a
#: gripper that the optimizer placed exactly on the surface.
MOLD_CLEARANCE_TOL = 1e-6

#: A cable whose 2x2 boundary determinant, after scaling each row to unit size, is below
#: this is treated as sitting exactly on a critical (Euler) load and gets NaN coefficients
#: (``flexplan.cable.beam``). Away from a critical load H_cr the scaled determinant is
#: ~|H - H_cr| / |H_cr|, so 1e-12 only catches H equal to H_cr up to round-off (a shape
#: there would be 1e12 times its unbuckled amplitude).
CRITICAL_LOAD_RTOL = 1e-12

#: Relative tolerance to which ``solve_length`` matches a cable's arc length to its fabric
#: length [-]. 100 times below ``LENGTH_RTOL``; the arc-length quadrature is good to ~1e-14.
LENGTH_SOLVE_RTOL = 1e-12

#: Relative distance from a critical load at which ``solve_length`` tests and brackets a
#: buckling branch [-]. Paper Sec. 3.5 tests the length "computed with the first critical
#: load"; exactly there Eq. (1) is singular, so the test is made 0.1 % above it. A root
#: closer to the pole than this would be a mode 1000 times its unbuckled amplitude.
BRANCH_MARGIN = 1e-3

#: Horizontal force [N] reported for a taut cable (chord >= fabric length): no slack
#: solution exists. Finite so that sums of squares and comparisons stay finite.
TAUT_H = 1e30
