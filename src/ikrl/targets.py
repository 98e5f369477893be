"""Target distributions in the reachable disc, shared by the environment and the datasets."""

from __future__ import annotations

import numpy as np

TARGET_DISTRIBUTIONS = ("thesis", "area_uniform")


def sample_targets(
    rng: np.random.Generator,
    size: int | tuple[int, ...],
    max_radius: float,
    distribution: str = "thesis",
    min_radius: float = 0.0,
) -> np.ndarray:
    """Draw targets of shape (*size, 2) from the annulus ``min_radius <= r <= max_radius``.

    ``"thesis"`` is eq. 4.4: angle ~ U[0, 2*pi), radius ~ U[min_radius, max_radius]
    (uniform in radius, so denser near the centre). ``"area_uniform"`` is uniform over
    the annulus' area (radius = sqrt of a uniform draw over r^2).
    """
    if distribution not in TARGET_DISTRIBUTIONS:
        raise ValueError(f"unknown target distribution {distribution!r}; expected one of {TARGET_DISTRIBUTIONS}")
    size = (size,) if isinstance(size, int) else tuple(size)
    beta = rng.uniform(0.0, 2.0 * np.pi, size)
    if distribution == "thesis":
        radius = rng.uniform(min_radius, max_radius, size)
    else:
        radius = np.sqrt(rng.uniform(min_radius**2, max_radius**2, size))
    return np.stack((radius * np.cos(beta), radius * np.sin(beta)), axis=-1)
