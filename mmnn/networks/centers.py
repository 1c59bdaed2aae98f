"""Where the RBF centres go, in the normalised input box [-1, 1]^d.

Three placements:

- :func:`grid_centers`: a tensor grid (the paper's "centres chosen to cover
  the expected range of the inputs");
- :func:`halton_centers`: a low-discrepancy (Halton) set filling the box,
  for many inputs where a grid would explode;
- :func:`trajectory_centers`: k-means centres of the inputs visited by a
  recorded run, so units sit where the state actually goes.

Each returns an ``(n_units, d)`` array; :func:`nearest_neighbour_width`
gives a matching Gaussian width.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import InvalidParameter

_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71)


def grid_centers(counts: Sequence[int]) -> np.ndarray:
    """Tensor grid with ``counts[i]`` evenly spaced points on axis i.

    An axis with one point has it at 0 (the middle of the range).
    """
    counts = [int(c) for c in counts]
    if not counts or any(c < 1 for c in counts):
        raise InvalidParameter("grid counts", counts, "need one count >= 1 per input")
    axes = [np.linspace(-1.0, 1.0, c) if c > 1 else np.zeros(1) for c in counts]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def grid_width(counts: Sequence[int]) -> float:
    """Default Gaussian width for a grid: the finest spacing, 2/(n-1)."""
    spaced = [int(c) for c in counts if int(c) > 1]
    return 2.0 / (max(spaced) - 1) if spaced else 1.0


def halton_centers(n_units: int, dim: int, skip: int = 1) -> np.ndarray:
    """First ``n_units`` points of the Halton sequence, mapped to [-1, 1]^dim.

    Args:
        n_units: number of points.
        dim: dimension (at most 20).
        skip: leading points dropped (index 0 is the origin of every base).
    """
    if n_units < 1:
        raise InvalidParameter("n_units", n_units, "must be >= 1")
    if not 1 <= dim <= len(_PRIMES):
        raise InvalidParameter("dim", dim, f"must be in 1..{len(_PRIMES)}")
    points = np.empty((n_units, dim))
    for axis, base in enumerate(_PRIMES[:dim]):
        for row, index in enumerate(range(skip, skip + n_units)):
            value, scale, i = 0.0, 1.0 / base, index
            while i > 0:
                value += (i % base) * scale
                i //= base
                scale /= base
            points[row, axis] = value
    return 2.0 * points - 1.0


def trajectory_centers(
    samples: np.ndarray, n_units: int, seed: int = 0, iterations: int = 50
) -> np.ndarray:
    """k-means centres of recorded (normalised) inputs.

    Args:
        samples: visited inputs, (T, d), already normalised.
        n_units: number of centres.
        seed: seed of the k-means++ initialisation.
        iterations: Lloyd iterations.
    """
    samples = np.asarray(samples, dtype=float)
    if samples.ndim != 2 or samples.shape[0] < n_units:
        raise InvalidParameter(
            "samples", samples.shape, f"need a (T, d) array with T >= {n_units}"
        )
    rng = np.random.default_rng(seed)
    centers = [samples[rng.integers(samples.shape[0])]]
    for _ in range(1, n_units):  # k-means++ seeding
        d2 = np.min([np.sum((samples - c) ** 2, axis=1) for c in centers], axis=0)
        total = d2.sum()
        probs = d2 / total if total > 0 else np.full(d2.size, 1.0 / d2.size)
        centers.append(samples[rng.choice(samples.shape[0], p=probs)])
    centers = np.array(centers)
    for _ in range(iterations):
        d2 = ((samples[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2)
        label = np.argmin(d2, axis=1)
        for k in range(n_units):
            members = samples[label == k]
            if members.size:
                centers[k] = members.mean(axis=0)
    return centers


def nearest_neighbour_width(centers: np.ndarray) -> float:
    """Mean distance from each centre to its nearest other centre."""
    centers = np.asarray(centers, dtype=float)
    if centers.shape[0] < 2:
        return 1.0
    d2 = ((centers[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2)
    np.fill_diagonal(d2, np.inf)
    return float(np.sqrt(d2.min(axis=1)).mean())
