"""Segments against spheres: whether straight legs miss every (grown) no-fly sphere."""

from __future__ import annotations

import numpy as np

PAIR_BLOCK_ELEMENTS = 1 << 20  # (pair, sphere) elements tested at once: ~8 MB an array


def segment_clear(a: np.ndarray, b: np.ndarray, centers: np.ndarray, radii: np.ndarray
                  ) -> np.ndarray:
    """Whether each segment a[i]-b[i] (shapes (M, 3)) misses every sphere, shape (M,)."""
    if radii.size == 0:
        return np.ones(a.shape[0], dtype=bool)
    d = b - a
    dd = np.maximum(np.einsum("md,md->m", d, d), 1e-12)[:, None]
    rel = centers[None, :, :] - a[:, None, :]  # (M, K, 3)
    rd = np.einsum("mkd,md->mk", rel, d)
    f = np.clip(rd / dd, 0.0, 1.0)
    dist2 = np.einsum("mkd,mkd->mk", rel, rel) - 2.0 * f * rd + f * f * dd
    return np.all(dist2 > (radii * radii)[None, :], axis=1)


def pairs_clear(nodes: np.ndarray, ii: np.ndarray, jj: np.ndarray, centers: np.ndarray,
                radii: np.ndarray) -> np.ndarray:
    """:func:`segment_clear` of the segments ``nodes[ii]``-``nodes[jj]`` (shape (M,)), from
    the nodes' dot products with each other and with the centres: no (M, K, 3) array."""
    if radii.size == 0:
        return np.ones(ii.size, dtype=bool)
    gram = nodes @ nodes.T  # (N, N)
    nc = nodes @ centers.T  # (N, K)
    sq = np.diag(gram)
    cc = np.einsum("kd,kd->k", centers, centers)
    r2 = (radii * radii)[None, :]
    out = np.empty(ii.size, dtype=bool)
    # in blocks of pairs: the (pairs, K) arrays grow with the cube of the sphere count
    # (42 route points a sphere), 5.9 GB at 60 spheres in one piece
    step = max(PAIR_BLOCK_ELEMENTS // radii.size, 1)
    for a in range(0, ii.size, step):
        i, j = ii[a:a + step], jj[a:a + step]
        gij, si, nci = gram[i, j], sq[i], nc[i]  # each gathered once
        dd = np.maximum(si + sq[j] - 2.0 * gij, 1e-12)[:, None]
        # (c - a).(b - a) and |c - a|^2 for a = nodes[i], b = nodes[j]
        rd = nc[j] - nci - (gij - si)[:, None]
        rel2 = cc[None, :] - 2.0 * nci + si[:, None]
        f = np.minimum(np.maximum(rd / dd, 0.0), 1.0)  # np.clip, without its dispatch
        out[a:a + step] = np.all(rel2 - 2.0 * f * rd + f * f * dd > r2, axis=1)
    return out
