"""Engine-side scene evaluation of a plan: stitched full-body poses, ball path, foot skate.

Pure numpy, shared by the synthesiser (F), the Blender side and the tests, so all of them see
the same motion.
"""

from .ball import ball_path
from .metrics import foot_skate, seam_foot_skate
from .poses import PlayerMotion, player_motions, world_poses

__all__ = ["ball_path", "foot_skate", "seam_foot_skate", "PlayerMotion", "player_motions",
           "world_poses"]
