"""The deformation engine: FAP values in, vertex positions of every mesh out."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from facecast.animation import _kernels
from facecast.animation.high_level import definition_matrix, expand_high_level
from facecast.errors import FacecastError
from facecast.model.face_model import FaceDefTable, FaceModel
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import FAPS, NUM_FAPS
from facecast.mpeg4.visemes import (
    BLEND_MAX,
    EXPRESSION_SELECT_MAX,
    INTENSITY_MAX,
    VISEME_SELECT_MAX,
)

#: Rigid transforms are applied after the mesh deformation, in stages: translations and scales,
#: then rotations of parts (eyeballs), then the head (FAP 48-50) on every mesh. Within a stage
#: rotations about one mesh go roll, pitch, yaw (R = R_yaw R_pitch R_roll).
HEAD_FAPS = (48, 49, 50)
#: The order of rotations about one mesh within a stage: roll, then pitch, then yaw.
ROTATION_ORDER = {50: 0, 48: 1, 49: 2, 25: 0, 26: 0, 23: 1, 24: 1}


def transform_key(fap: int, field: str) -> tuple[int, int, int]:
    """Where a FAP's rigid transform comes in the engine's order: stage, rotation order, FAP."""
    stage = 2 if fap in HEAD_FAPS else (1 if field == "rotation" else 0)
    return stage, ROTATION_ORDER.get(fap, fap), fap

BATCH = 256
_KINDS = {"translation": 0, "scale": 1, "rotation": 2}
#: A bound standing for "no border": finite, so the kernels' fast maths stays exact.
_OPEN = 1e300
#: Engine columns: the 68 FAPs, then the weight (0..63) of each viseme 0..14 and each
#: expression 0..6, which drive FaceDefTables of FAP 1 and 2 (highLevelSelect).
VISEME_COLUMNS = NUM_FAPS
EXPRESSION_COLUMNS = VISEME_COLUMNS + VISEME_SELECT_MAX + 1
N_COLUMNS = EXPRESSION_COLUMNS + EXPRESSION_SELECT_MAX + 1
_UNIDIRECTIONAL = np.array([f.index for f in FAPS if f.bidirectional is False])


def selected_tables(face: FaceModel) -> list[FaceDefTable]:
    """The tables that drive the face: a 'user' table of a FAP replaces the 'auto' entries of
    that FAP on the meshes it names; 'auto' entries on other meshes stay."""
    user: dict[tuple[int, int | None], set[str]] = {}
    for t in face.tables:
        if t.origin == "user":
            key = (t.fap, t.high_level_select)
            user.setdefault(key, set()).update(e.mesh for e in [*t.meshes, *t.transforms])
    out = []
    for t in face.tables:
        taken = user.get((t.fap, t.high_level_select))
        if t.origin == "user" or not taken:
            out.append(t)
            continue
        meshes = [m for m in t.meshes if m.mesh not in taken]
        transforms = [tr for tr in t.transforms if tr.mesh not in taken]
        if meshes or transforms:
            out.append(FaceDefTable(t.fap, meshes, transforms, t.high_level_select, t.origin))
    return out


def table_column(table: FaceDefTable) -> int:
    """The engine column that drives a table: FAP n - 1, or the weight column of the viseme
    or expression a FAP 1 / FAP 2 table selects (highLevelSelect)."""
    if table.fap > 2:
        return table.fap - 1
    if table.high_level_select is None:
        raise FacecastError(f"a FaceDefTable of FAP {table.fap} needs a highLevelSelect")
    start = VISEME_COLUMNS if table.fap == 1 else EXPRESSION_COLUMNS
    return start + int(table.high_level_select)


class Deformer:
    """A face's animation tables compiled for fast evaluation, one frame or many at a time."""

    def __init__(self, face: FaceModel) -> None:
        self.face = face
        names = list(face.meshes)
        sizes = [face.meshes[n].n_vertices for n in names]
        starts = np.concatenate(([0], np.cumsum(sizes)))
        self.slices: dict[str, slice] = {n: slice(int(a), int(b))
                                         for n, a, b in zip(names, starts[:-1], starts[1:],
                                                            strict=True)}
        self.neutral = np.concatenate([face.meshes[n].vertices for n in names]).reshape(-1, 3)
        tables = selected_tables(face)
        self._compile_meshes(tables)
        self._compile_transforms(tables)
        self.viseme_defs = definition_matrix(face.visemes, VISEME_SELECT_MAX + 1)
        self.expression_defs = definition_matrix(face.expressions, EXPRESSION_SELECT_MAX + 1)

    # -------------------------------------------------------------- compilation
    def _compile_meshes(self, tables: list[FaceDefTable]) -> None:
        names = list(self.slices)
        coefs: list[tuple[int, float, float, float, np.ndarray, np.ndarray, int]] = []
        for t in tables:
            for m in t.meshes:
                b = m.interval_borders
                n_int = len(b) - 1
                offset = self.slices[m.mesh].start
                for k in range(n_int):
                    lo, hi = float(b[k]), float(b[k + 1])
                    if k == 0 and lo < 0:
                        lo = -_OPEN  # the outer intervals extend past the last border
                    if k == n_int - 1 and hi > 0:
                        hi = _OPEN
                    base = min(max(0.0, lo), hi)
                    coefs.append((table_column(t), lo, hi, base, m.coord_index + offset,
                                  m.displacements[:, k, :], names.index(m.mesh)))
        coefs.sort(key=lambda c: c[0])
        fap_of = np.array([c[0] for c in coefs], dtype=np.int64)
        self._fap_ptr = np.searchsorted(fap_of, np.arange(N_COLUMNS + 1)).astype(np.int64)
        self._lo = np.array([c[1] for c in coefs], dtype=np.float64)
        self._hi = np.array([c[2] for c in coefs], dtype=np.float64)
        self._base = np.array([c[3] for c in coefs], dtype=np.float64)
        self._coef_mesh = np.array([c[6] for c in coefs], dtype=np.int64)
        counts = [len(c[4]) for c in coefs]
        self._ptr = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
        self._vidx = (np.concatenate([c[4] for c in coefs]).astype(np.int64) if coefs
                      else np.zeros(0, np.int64))
        self._disp = (np.ascontiguousarray(np.concatenate([c[5] for c in coefs]))
                      if coefs else np.zeros((0, 3)))

    def _compile_transforms(self, tables: list[FaceDefTable]) -> None:
        names = list(self.slices)
        rows = []
        for t in tables:
            for tr in t.transforms:
                vec = np.zeros(4)
                value = np.asarray(getattr(tr, tr.field), float)
                vec[:len(value)] = value
                if tr.field == "rotation":
                    vec[:3] /= np.linalg.norm(vec[:3])
                center = tr.center if tr.center is not None else np.zeros(3)
                rows.append((transform_key(t.fap, tr.field), table_column(t),
                             names.index(tr.mesh), _KINDS[tr.field], vec, center))
        rows.sort(key=lambda r: r[0])
        self._tr_fap = np.array([r[1] for r in rows], dtype=np.int64)
        self._tr_mesh = np.array([r[2] for r in rows], dtype=np.int64)
        self._tr_kind = np.array([r[3] for r in rows], dtype=np.int64)
        self._tr_vec = np.array([r[4] for r in rows], dtype=np.float64).reshape(-1, 4)
        self._tr_center = np.array([r[5] for r in rows], dtype=np.float64).reshape(-1, 3)
        self._mesh_start = np.array([s.start for s in self.slices.values()], dtype=np.int64)
        self._mesh_end = np.array([s.stop for s in self.slices.values()], dtype=np.int64)

    # -------------------------------------------------------------- evaluation
    @property
    def table_bytes(self) -> int:
        """Memory held by the compiled tables."""
        return sum(a.nbytes for a in (self._fap_ptr, self._lo, self._hi, self._base,
                                      self._coef_mesh, self._ptr, self._vidx, self._disp,
                                      self._tr_vec, self._tr_center))

    def effective_values(self, seq: FapSequence) -> np.ndarray:
        """Engine input (frames x 90) for a sequence: the 68 low-level values, FAP 1 and 2
        expanded through the face's definitions into the FAPs the frame does not send, then
        the viseme and expression weights (0..63) that drive FaceDefTables of FAP 1 and 2.

        A low-level FAP sent in a frame is that FAP's value: FAP 1 and 2 are the same motion
        told at a higher level (a stream may carry both, for players that ignore one), so they
        fill in the FAPs the frame leaves out instead of adding to those it sends."""
        n = seq.n_frames
        values = np.zeros((n, N_COLUMNS))
        values[:, :NUM_FAPS] = np.where(seq.mask, seq.values, 0.0)
        values[:, :2] = 0.0
        if seq.mask[:, :2].any():
            present = seq.mask[:, :2]
            expanded = expand_high_level(seq.visemes, seq.expressions, present,
                                         self.viseme_defs, self.expression_defs)
            values[:, :NUM_FAPS] += np.where(seq.mask, 0.0, expanded)
            values[:, :2] = 0.0
            rows = np.arange(n)
            v, e = seq.visemes, seq.expressions
            blend = np.clip(v[:, 2], 0, BLEND_MAX) * present[:, 0]
            np.add.at(values, (rows, VISEME_COLUMNS + v[:, 0]), blend)
            np.add.at(values, (rows, VISEME_COLUMNS + v[:, 1]),
                      (BLEND_MAX - blend) * present[:, 0])
            for field in (1, 3):
                weight = np.clip(e[:, field], 0, INTENSITY_MAX) * present[:, 1]
                np.add.at(values, (rows, EXPRESSION_COLUMNS + e[:, field - 1]), weight)
        return values

    def deform(self, values: np.ndarray) -> np.ndarray:
        """Positions of all vertices (N x 3, meshes concatenated) for one frame of 68 values
        (or of 90, as made by ``effective_values``)."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        if values.shape not in ((NUM_FAPS,), (N_COLUMNS,)):
            raise FacecastError(f"deform needs 68 FAP values, not shape {values.shape}")
        return self.deform_batch(values[None, :])[0]

    def deform_batch(self, values: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Positions (frames x N x 3) for many frames of 68 values."""
        values = np.asarray(values, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] not in (NUM_FAPS, N_COLUMNS):
            raise FacecastError(f"deform_batch needs (frames, 68) values, not {values.shape}")
        if values.shape[1] == NUM_FAPS:
            values = np.pad(values, ((0, 0), (0, N_COLUMNS - NUM_FAPS)))
        values = np.ascontiguousarray(values)
        if not np.all(np.isfinite(values)):
            raise FacecastError("deform_batch: FAP values must be finite")
        if np.any(values[:, _UNIDIRECTIONAL] < 0):
            # A unidirectional FAP (open_jaw, lift_cheek, ...) has no motion below 0.
            values = values.copy()
            values[:, _UNIDIRECTIONAL] = np.maximum(values[:, _UNIDIRECTIONAL], 0.0)
        shape = (len(values), len(self.neutral), 3)
        if out is None:
            out = np.empty(shape)
        elif out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise FacecastError(f"deform_batch: out must be a C-contiguous float64 {shape} array")
        _kernels.deform_frames(values, self.neutral, self._fap_ptr, self._lo, self._hi,
                               self._base, self._ptr, self._vidx, self._disp, self._coef_mesh,
                               self._tr_fap, self._tr_mesh, self._tr_kind, self._tr_vec,
                               self._tr_center, self._mesh_start, self._mesh_end, out)
        return out

    def mesh_positions(self, positions: np.ndarray) -> dict[str, np.ndarray]:
        """Split concatenated positions ((..., N, 3)) into one array per mesh."""
        return {name: positions[..., s, :] for name, s in self.slices.items()}

    def frames(self, seq: FapSequence, batch: int = BATCH) -> Iterator[np.ndarray]:
        """Positions (N x 3) of each frame of a sequence, computed a batch at a time."""
        values = self.effective_values(seq)
        for lo in range(0, len(values), batch):
            yield from self.deform_batch(values[lo:lo + batch])
