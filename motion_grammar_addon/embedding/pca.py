"""PCA baseline on the same standardised frames as the autoencoder (thesis table 4.1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class PCA:
    mean: np.ndarray
    components: np.ndarray        # (k, D), orthonormal rows

    @classmethod
    def fit(cls, x: np.ndarray, k: int) -> "PCA":
        mean = x.mean(axis=0)
        _, _, vt = np.linalg.svd(x - mean, full_matrices=False)
        return cls(mean, vt[:k].copy())

    def transform(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mean) @ self.components.T

    def reconstruct(self, x: np.ndarray) -> np.ndarray:
        return self.transform(x) @ self.components + self.mean
