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
import scipy  # scipy.cluster and scipy.stats load on first use

from .._validation import seed as valid_seed
from ..errors import InvalidParameter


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

    The unscrambled sequence of :class:`scipy.stats.qmc.Halton` (the radical
    inverses in the first ``dim`` primes).

    Args:
        n_units: number of points.
        dim: dimension.
        skip: leading points dropped (index 0 is the origin of every base).
    """
    if n_units < 1:
        raise InvalidParameter("n_units", n_units, "must be >= 1")
    if dim < 1:
        raise InvalidParameter("dim", dim, "must be >= 1")
    sequence = scipy.stats.qmc.Halton(d=dim, scramble=False)
    if skip:
        sequence.fast_forward(skip)
    return 2.0 * sequence.random(n_units) - 1.0


def trajectory_centers(
    samples: np.ndarray, n_units: int, seed: int = 0, iterations: int = 50
) -> np.ndarray:
    """k-means centres of recorded (normalised) inputs.

    :func:`scipy.cluster.vq.kmeans2` with k-means++ seeding.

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
    if not np.all(np.isfinite(samples)):
        raise InvalidParameter("samples", samples.shape, "must be finite")
    rng = np.random.default_rng(valid_seed(seed, "trajectory_seed"))
    centers, _ = scipy.cluster.vq.kmeans2(
        samples, n_units, iter=iterations, minit="++", missing="raise", seed=rng
    )
    return centers


def nearest_neighbour_width(centers: np.ndarray) -> float:
    """Mean distance from each centre to its nearest other centre."""
    centers = np.asarray(centers, dtype=float)
    if centers.shape[0] < 2:
        return 1.0
    d2 = ((centers[:, None, :] - centers[None, :, :]) ** 2).sum(axis=2)
    np.fill_diagonal(d2, np.inf)
    return float(np.sqrt(d2.min(axis=1)).mean())
