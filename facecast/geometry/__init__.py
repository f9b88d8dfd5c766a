"""Geometry above the animation engine: meshes at other resolutions (simplify)."""
