"""Motion data: skeletons, motions, BVH I/O, forward kinematics and the thesis 2.1 algebra.

Everything is numpy; quaternions are (w, x, y, z). BVH files are read in their own units
and axes; :func:`units.to_court_frame` converts to metres, Z up.
"""

from .bvh import read_bvh, write_bvh
from .motion import Motion
from .skeleton import Skeleton

__all__ = ["Skeleton", "Motion", "read_bvh", "write_bvh"]
