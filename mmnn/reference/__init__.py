"""Independent closed-form references, written without Pinocchio.

The tests compare these hand-derived models with what Pinocchio computes
from a URDF, so a mistake in the URDF or in how mmnn calls Pinocchio shows.
"""

from .planar_3r import Planar3R, PlanarLink, canonical_links, planar_3r_urdf

__all__ = ["Planar3R", "PlanarLink", "canonical_links", "planar_3r_urdf"]
