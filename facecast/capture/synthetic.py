"""Marker data made from a face and a FAP sequence: truth to test the capture against.

Every feature point of the face becomes a marker named ``FP_G_N`` on that point, and four
points of the skull (top, back, left and right above the ears) become the rigid markers
``SKULL_TOP``, ``SKULL_BACK``, ``SKULL_L``, ``SKULL_R``: the deformer moves them with the head
(FAP 48-50) only.
"""

from __future__ import annotations

import numpy as np

from facecast.animation.engine import Deformer
from facecast.capture.marker_map import STAB, MarkerMap
from facecast.capture.markers import MarkerData
from facecast.model.face_model import FaceModel
from facecast.model.fap_sequence import FapSequence

SKULL = ("SKULL_TOP", "SKULL_BACK", "SKULL_L", "SKULL_R")


def marker_name(fp: str) -> str:
    """The marker name of a feature point in synthetic data ('FP_8_3' for 8.3)."""
    return "FP_" + fp.replace(".", "_")


def skull_vertices(face: FaceModel, deformer: Deformer) -> np.ndarray:
    """Indices (into the deformer's vertices) of four skull points no face FAP moves."""
    skin = max(face.meshes, key=lambda n: face.meshes[n].n_vertices)
    v = face.meshes[skin].vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    mid = (lo + hi) / 2
    targets = [(mid[0], hi[1], mid[2]), (mid[0], mid[1] + 0.3 * (hi[1] - mid[1]), lo[2]),
               (hi[0], mid[1] + 0.5 * (hi[1] - mid[1]), mid[2]),
               (lo[0], mid[1] + 0.5 * (hi[1] - mid[1]), mid[2])]
    picks = [int(np.argmin(np.linalg.norm(v - np.array(t), axis=1))) for t in targets]
    return np.array(picks) + deformer.slices[skin].start


def face_markers(face: FaceModel, sequence: FapSequence, deformer: Deformer | None = None,
                 points: tuple[str, ...] | None = None) -> tuple[MarkerData, MarkerMap]:
    """Marker data (metres, no noise) of a face animated by a sequence, and its marker map."""
    deformer = deformer or Deformer(face)
    fps = tuple(points or face.feature_points)
    idx = [deformer.slices[face.feature_points[fp].mesh].start + face.feature_points[fp].vertex
           for fp in fps]
    idx = np.concatenate([np.array(idx, dtype=int), skull_vertices(face, deformer)])
    pos = np.stack([frame[idx] for frame in deformer.frames(sequence)])
    names = tuple(marker_name(fp) for fp in fps) + SKULL
    data = MarkerData(names, pos, sequence.fps, sequence.frame_numbers.copy(), "synthetic")
    mapping = MarkerMap({marker_name(fp): fp for fp in fps}, SKULL, (),
                        {n: None for n in names}, "synthetic map")
    return data, mapping


def map_text(mapping: MarkerMap) -> str:
    """A marker map as the text format reads it."""
    lines = ["# marker  feature point | stab | ignore"]
    lines += [f"{m} {fp}" for m, fp in mapping.points.items()]
    lines += [f"{m} {STAB}" for m in mapping.stab]
    lines += [f"{m} ignore" for m in mapping.ignore]
    return "\n".join(lines) + "\n"
