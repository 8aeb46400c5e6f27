"""flexplan: gripper trajectories for robotic draping of woven prepreg plies.

The method is Krogh, Sherwood & Jakobsen (2019), "Generation of feasible gripper
trajectories in automated composite draping by means of optimization", Advanced
Manufacturing: Polymer & Composites Science 5(4) 234-249. All quantities are SI
(metres, newtons, seconds, radians) unless a name says otherwise (``*_deg``).
"""

import os

from flexplan._version import __version__

# One BLAS thread unless the caller chose otherwise (read when numpy is first imported,
# so it only takes effect when flexplan comes first, as in the ``flexplan`` command).
# The planner's dense algebra is small (SLSQP's subproblems over ~70 coordinates, stacked
# joint Newton systems of ~100 x 100), where OpenBLAS's threads cost more than they give:
# the 6x4 kit's first two iterations took 21.4 s with one thread against 32.3 s with two
# on the 2-core machine, and 69 stacked 116 x 116 solves 7.3 ms against 19.8 ms with
# another process beside (``benchmarks/bench_threads.py``); batch jobs run one planner
# per core anyway.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

__all__ = ["__version__"]
