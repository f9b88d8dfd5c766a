"""Geometry above the animation engine: meshes at other resolutions (simplify), and the
multiresolution face of chapter 12.4.2 (quadrics, collapse, clusters, distance, lod)."""
