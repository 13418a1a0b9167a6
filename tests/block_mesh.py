"""Structured quad meshes for the verification tests (used by tests only): rectangular blocks and annular sectors."""

from __future__ import annotations

import numpy as np


def block_mesh(
    width: float, height: float, nx: int, ny: int, origin=(0.0, 0.0), distortion: float = 0.0, seed: int = 0
):
    """(node_X (N, 2), elem_nodes (E, 4) counter-clockwise) of a width x height block.
    Interior nodes are moved randomly by up to `distortion` x the element size."""
    x = np.linspace(0.0, width, nx + 1)
    y = np.linspace(0.0, height, ny + 1)
    X = np.stack(np.meshgrid(x, y, indexing="xy"), axis=-1).reshape(-1, 2)
    if distortion > 0.0:
        rng = np.random.default_rng(seed)
        interior = (X[:, 0] > 0) & (X[:, 0] < width) & (X[:, 1] > 0) & (X[:, 1] < height)
        X[interior] += distortion * rng.uniform(-1, 1, (interior.sum(), 2)) * [width / nx, height / ny]
    X += np.asarray(origin, float)
    j, i = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    n0 = (j * (nx + 1) + i).ravel()
    quads = np.stack([n0, n0 + 1, n0 + nx + 2, n0 + nx + 1], axis=1)
    return X, quads


def block_boundary(nx: int, ny: int) -> dict:
    """Node indices of the block's sides (`bottom`, `right`, `top`, `left`) and the
    counter-clockwise outer boundary chain (`outline`)."""
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    bottom, top, left, right = idx[0], idx[-1], idx[:, 0], idx[:, -1]
    outline = np.concatenate([bottom[:-1], right[:-1], top[::-1][:-1], left[::-1][:-1]])
    return {"bottom": bottom, "right": right, "top": top, "left": left, "outline": outline}


def annulus_sector_mesh(r_in: float, r_out: float, n_r: int, n_t: int, angle: float = np.pi / 2):
    """Quarter (by default) annulus from angle 0 to `angle`: node_X, elem_nodes, and the
    node sets `inner`, `outer`, `start` (on angle 0) and `end` (on `angle`)."""
    r = np.linspace(r_in, r_out, n_r + 1)
    t = np.linspace(0.0, angle, n_t + 1)
    R, T = np.meshgrid(r, t, indexing="xy")
    X = np.stack([R * np.cos(T), R * np.sin(T)], axis=-1).reshape(-1, 2)
    j, i = np.meshgrid(np.arange(n_t), np.arange(n_r), indexing="ij")
    n0 = (j * (n_r + 1) + i).ravel()
    quads = np.stack([n0, n0 + 1, n0 + n_r + 2, n0 + n_r + 1], axis=1)
    idx = np.arange(len(X)).reshape(n_t + 1, n_r + 1)
    return X, quads, {"inner": idx[:, 0], "outer": idx[:, -1], "start": idx[0], "end": idx[-1]}
