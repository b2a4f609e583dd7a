"""diversity
=========

K-means diversity of a set of grasps, the peers' routine (HALO ``evaluate_cluster.py:235-242``, DVQ
``diverse_grasp/diversity.py:7-15``): ``scipy.cluster.vq.kmeans(X, 20)``, ``vq`` to assign, then the entropy (natural log,
at most ln 20 = 3.00) of the cluster histogram and the cluster size (mean distance of each sample to its centroid).

Two feature spaces, both labelled: ``params61`` (DVQ: the raw 61-D parameter vectors) and ``keypoints_cm`` (HALO: 21
keypoints, root-centred and canonically rotated, in cm, flattened to 63-D). Seeded; no whitening (as the peers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Number of clusters (HALO and DVQ).
N_CLUSTERS = 20


@dataclass
class DiversityResult:
    entropy: float
    cluster_size: float
    space: str
    n: int


def canonical_keypoints_cm(keypoints: np.ndarray) -> np.ndarray:
    """(N, 21, 3) metres -> (N, 63) cm: wrist at the origin, middle-finger root bone along +y, palm normal along +z.

    HALO's ``transform_to_canonical``; keypoint order wrist, thumb(4), index(4), middle(4), ring(4), little(4).
    """
    kp = np.asarray(keypoints, dtype=np.float64)
    kp = kp - kp[:, :1]
    y = kp[:, 9] / np.linalg.norm(kp[:, 9], axis=1, keepdims=True)  # middle MCP
    n = np.cross(kp[:, 5], kp[:, 17])  # index MCP x little MCP
    z = n - y * np.einsum("ni,ni->n", n, y)[:, None]
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    x = np.cross(y, z)
    R = np.stack([x, y, z], axis=1)  # (N, 3, 3) rows are the new axes
    return (np.einsum("nij,nkj->nki", R, kp) * 100.0).reshape(len(kp), -1)


def kmeans_diversity(X: np.ndarray, space: str, seed: int = 0, k: int = N_CLUSTERS) -> DiversityResult | None:
    """Entropy and cluster size of (N, D) features; None when there are fewer samples than clusters."""
    from scipy.cluster.vq import kmeans, vq
    from scipy.stats import entropy

    X = np.asarray(X, dtype=np.float64)
    if len(X) < k:
        return None
    centroids, _ = kmeans(X, k, seed=np.random.default_rng(seed))
    labels, dist = vq(X, centroids)
    counts = np.bincount(labels, minlength=k)
    return DiversityResult(float(entropy(counts)), float(dist.mean()), space, len(X))
