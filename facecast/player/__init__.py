"""The players: pictures of a face animation.

- 3D: camera (pinhole camera, preset views), raster (numba z-buffer rasterizer, Gouraud
  shading), render3d (the software renderer of a face), window (real-time window, pygame);
- 2D: face2d_model, face2d_build, face2d_io (the 2D face: its model, its builder from a 3D
  face, its file; face2d names them all), warp2d (the warped 2D player);
- vector: svg_extract (per-frame 2D data of an animation), svg (animated and Gouraud SVG);
- output: video (MP4 / WebM videos and PNG frames), size (picture sizes).

The names below are imported on first use (numba and OpenCV load slowly).
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "Camera": "camera", "frontal": "camera", "three_quarter": "camera",
    "rasterize": "raster", "shade": "raster", "vertex_normals": "raster",
    "Renderer": "render3d", "render_animation": "render3d",
    "write_video": "video", "write_png_frames": "video",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> object:
    """A name of the list above, imported from its module on first use."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'facecast.player' has no attribute {name!r}")
    return getattr(importlib.import_module(f"facecast.player.{module}"), name)
