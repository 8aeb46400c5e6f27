"""flexplan: gripper trajectories for robotic draping of woven prepreg plies.

The method is Krogh, Sherwood & Jakobsen (2019), "Generation of feasible gripper
trajectories in automated composite draping by means of optimization", Advanced
Manufacturing: Polymer & Composites Science 5(4) 234-249. All quantities are SI
(metres, newtons, seconds, radians) unless a name says otherwise (``*_deg``).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("flexplan")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
