"""Motion embedding (thesis chapter 4): stacked autoencoders, segmentation and classification.

torch is optional: importing this package does not import it; training, loading a model and
discovering clips do (``MissingDependencyError`` with the install hint when it is absent).
"""

from .frames import pose_features, skeleton_signature, stack_windows

__all__ = ["pose_features", "skeleton_signature", "stack_windows"]
