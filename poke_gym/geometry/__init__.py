"""Geometry: inner and outer bounds of the unknown convex object (pure numpy/scipy).

``GeometryBounds`` keeps the convex hull of known surface points (inner) and an intersection
of provably valid half-spaces (outer: workspace, table, silhouettes, free space), both
summarised by support offsets over ``support_directions()``.
"""

from poke_gym.geometry.bounds import GeometryBounds, GeometrySummary
from poke_gym.geometry.directions import support_directions
from poke_gym.geometry.silhouette import top_silhouette_halfspaces, view_silhouette_halfspaces

__all__ = [
    "GeometryBounds",
    "GeometrySummary",
    "support_directions",
    "top_silhouette_halfspaces",
    "view_silhouette_halfspaces",
]
