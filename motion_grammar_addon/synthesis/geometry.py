"""Small vectorised geometry helpers: angles, polylines, point-to-line distances."""

from __future__ import annotations

import numpy as np


def wrap(angle):
    """Angles to (-pi, pi]."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def polyline_project(points: np.ndarray, poly: np.ndarray, cum: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point (m,2) to the polyline (s+1,2) and its arc-length parameter."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    a = poly[:-1]
    ab = poly[1:] - a
    ll = np.einsum("ij,ij->i", ab, ab)
    ll = np.where(ll < 1e-12, 1e-12, ll)
    ap = pts[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("mij,ij->mi", ap, ab) / ll, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    d = np.hypot(pts[:, None, 0] - closest[..., 0], pts[:, None, 1] - closest[..., 1])
    k = np.argmin(d, axis=1)
    rows = np.arange(pts.shape[0])
    seglen = np.sqrt(ll)
    s = cum[k] + t[rows, k] * seglen[k]
    return d[rows, k], s


def polyline_point(poly: np.ndarray, cum: np.ndarray, s: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Points (m,2) and tangent headings (m,) at arc lengths ``s`` (clamped to the ends)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, cum[-1])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(poly) - 2)
    seg = poly[k + 1] - poly[k]
    seglen = np.maximum(cum[k + 1] - cum[k], 1e-9)
    t = ((s - cum[k]) / seglen)[:, None]
    return poly[k] + t * seg, np.arctan2(seg[:, 1], seg[:, 0])


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points p (m,2) to segments a->b (m,2 each or 2,)."""
    ab = b - a
    ll = np.maximum(np.sum(ab * ab, axis=-1), 1e-12)
    t = np.clip(np.sum((p - a) * ab, axis=-1) / ll, 0.0, 1.0)
    c = a + t[..., None] * ab
    return np.hypot(p[..., 0] - c[..., 0], p[..., 1] - c[..., 1])
