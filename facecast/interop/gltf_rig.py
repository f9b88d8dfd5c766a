"""A face's animation tables as a glTF rig: morph targets (one per linear piece of each
FaceDefMesh interval) and chains of rigid steps (translations, scales, rotations about a
centre) per mesh, in the order the deformation engine applies them, and their values per
frame.

The engine moves a vertex of mesh m to A_m(p + sum_j (clamp(x_j, lo_j, hi_j) - base_j) d_j),
where A_m composes the mesh's FaceDefTransforms (translations and scales, then part rotations,
then the head's FAP 48-50), each about its centre. A piece [a, b] of an interval that lies on
one side of 0 is a morph target: its weight (clamp(x, a, b) - base) / S times the target S d
(or -S d below 0) is the piece's term, exactly. S is the piece's extent (a FAP's intra range
for an open end), or, fitted to an animation, the furthest the animation drives it, so the
weights run 0..1 and the target is the shape at the animation's extreme. A_m is a chain
of glTF nodes: a rotation or scale about c is a node at c turning (scaling) a child at -c.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from facecast.animation.engine import (
    EXPRESSION_COLUMNS,
    N_COLUMNS,
    ROTATION_ORDER,
    VISEME_COLUMNS,
    selected_tables,
    table_column,
    transform_key,
)
from facecast.model.face_model import FaceModel
from facecast.mpeg4.faps import FAPS, NUM_FAPS
from facecast.mpeg4.visemes import BLEND_MAX, INTENSITY_MAX

__all__ = ["ROTATION_ORDER", "Rig", "Step", "Target", "column_name", "engine_values",
           "quaternion"]

_UNIDIRECTIONAL = np.array([f.index for f in FAPS if f.bidirectional is False])


def column_name(column: int) -> str:
    """The name of an engine column: a FAP's name, or a viseme's or expression's weight."""
    if column < NUM_FAPS:
        return FAPS[column].name
    if column < EXPRESSION_COLUMNS:
        return f"viseme {column - VISEME_COLUMNS}"
    return f"expression {column - EXPRESSION_COLUMNS}"


def _nominal(column: int) -> float:
    """A FAP's usual extent (its intra-coding range), the scale of an open-ended target."""
    if column >= NUM_FAPS:
        return float(BLEND_MAX if column < EXPRESSION_COLUMNS else INTENSITY_MAX)
    return float(FAPS[column].i_range or 1024)


def engine_values(values: np.ndarray) -> np.ndarray:
    """Engine input (frames x 90) as the engine uses it: unidirectional FAPs held at >= 0."""
    values = np.asarray(values, dtype=np.float64)
    if values.shape[1] == NUM_FAPS:
        values = np.pad(values, ((0, 0), (0, N_COLUMNS - NUM_FAPS)))
    values = values.copy()
    values[:, _UNIDIRECTIONAL] = np.maximum(values[:, _UNIDIRECTIONAL], 0.0)
    return values


def quaternion(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotations by ``angle`` (n,) about a unit axis."""
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    return np.column_stack([np.outer(np.sin(half), axis), np.cos(half)])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a b of quaternion rows (x, y, z, w): b first, then a."""
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.column_stack([aw * bx + ax * bw + ay * bz - az * by,
                            aw * by - ax * bz + ay * bw + az * bx,
                            aw * bz + ax * by - ay * bx + az * bw,
                            aw * bw - ax * bx - ay * by - az * bz])


@dataclass(frozen=True)
class Target:
    """One morph target: a linear piece [lo, hi] of one interval of one column's table on
    one mesh; weight (clamp(x, lo, hi) - base) * sign / scale moves vertices ``index`` by
    ``delta``."""

    mesh: str
    column: int
    lo: float
    hi: float
    base: float
    sign: float
    scale: float
    index: np.ndarray
    delta: np.ndarray
    name: str

    def weights(self, values: np.ndarray) -> np.ndarray:
        """The target's weight in each frame of engine values (frames x 90)."""
        x = values[:, self.column]
        return (np.clip(x, self.lo, self.hi) - self.base) * (self.sign / self.scale)


@dataclass(frozen=True)
class Step:
    """Rigid transforms of one kind the engine applies in a row: ``rows`` of (column,
    vector), about ``center`` (rotations and scales)."""

    kind: str  # 'translation', 'scale' or 'rotation'
    center: tuple[float, float, float]
    rows: tuple[tuple[int, tuple[float, ...]], ...]

    @property
    def faps(self) -> tuple[int, ...]:
        """The FAP numbers (engine columns + 1) that drive the step."""
        return tuple(c + 1 for c, _ in self.rows)

    def values(self, values: np.ndarray) -> np.ndarray:
        """Per frame: a translation (n x 3), a scale (n x 3) or a quaternion (n x 4)."""
        n = len(values)
        if self.kind == "translation":
            out = np.zeros((n, 3))
            for column, vec in self.rows:
                out += np.outer(values[:, column], vec[:3])
            return out
        if self.kind == "scale":
            out = np.ones((n, 3))
            for column, vec in self.rows:
                out *= 1.0 + np.outer(values[:, column], vec[:3])
            return out
        q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        for column, vec in self.rows:  # each later rotation turns the result of the earlier
            q = _qmul(quaternion(np.asarray(vec[:3]), values[:, column] * vec[3]), q)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        # one hemisphere from frame to frame, so interpolation takes the short way
        flip = np.cumprod(np.where(np.einsum("ij,ij->i", q[1:], q[:-1]) < 0, -1.0, 1.0))
        q[1:] *= flip[:, None]
        return q


@dataclass
class Rig:
    """The morph targets of each mesh and the chain of rigid steps of each mesh (outermost
    first), from a face's selected animation tables."""

    targets: dict[str, list[Target]] = field(default_factory=dict)
    chains: dict[str, list[Step]] = field(default_factory=dict)

    @classmethod
    def of(cls, face: FaceModel) -> Rig:
        """The rig of a face with animation tables."""
        rig = cls({name: [] for name in face.meshes}, {name: [] for name in face.meshes})
        tables = selected_tables(face)
        for t in tables:
            column = table_column(t)
            for m in t.meshes:
                rig.targets[m.mesh].extend(_pieces(m, column))
        for name in rig.targets:
            _unique_names(rig.targets[name])
        rows: dict[str, list] = {name: [] for name in face.meshes}
        for t in tables:
            for tr in t.transforms:
                vec = np.zeros(4)
                value = np.asarray(getattr(tr, tr.field), float)
                vec[:len(value)] = value
                if tr.field == "rotation":
                    vec[:3] /= np.linalg.norm(vec[:3])
                center = tr.center if tr.center is not None else np.zeros(3)
                rows[tr.mesh].append((transform_key(t.fap, tr.field), tr.field,
                                      table_column(t), tuple(vec),
                                      tuple(float(c) for c in center)))
        for name, mine in rows.items():
            mine.sort(key=lambda r: r[0])
            steps: list[Step] = []
            for _, kind, column, vec, center in mine:
                centre = (0.0, 0.0, 0.0) if kind == "translation" else center
                last = steps[-1] if steps else None
                if last is not None and last.kind == kind and last.center == centre:
                    steps[-1] = Step(kind, centre, (*last.rows, (column, vec)))
                else:
                    steps.append(Step(kind, centre, ((column, vec),)))
            rig.chains[name] = steps[::-1]
        return rig

    def fitted(self, values: np.ndarray) -> Rig:
        """The rig with each target scaled to the animation: weight 1 at the frame that
        drives it furthest (targets it never drives keep their extent)."""
        targets = {}
        for mesh, ts in self.targets.items():
            mine = []
            for t in ts:
                reach = float(np.max(np.abs(t.weights(values)), initial=0.0)) * t.scale
                if reach > 0:
                    t = replace(t, scale=reach, delta=t.delta * (reach / t.scale))
                mine.append(t)
            targets[mesh] = mine
        return Rig(targets, self.chains)

    def columns(self) -> set[int]:
        """The engine columns that move something."""
        out = {t.column for ts in self.targets.values() for t in ts}
        return out | {c for chain in self.chains.values() for s in chain for c, _ in s.rows}


def _pieces(entry, column: int) -> list[Target]:
    """The morph targets of one FaceDefMesh: each interval, split at 0, as the engine
    reads it (the outer intervals reach past the outermost borders)."""
    b = entry.interval_borders
    n_int = len(b) - 1
    name = column_name(column)
    out = []
    for k in range(n_int):
        lo, hi = float(b[k]), float(b[k + 1])
        if k == 0 and lo < 0:
            lo = -np.inf
        if k == n_int - 1 and hi > 0:
            hi = np.inf
        disp = entry.displacements[:, k, :]
        keep = np.any(disp != 0, axis=1)
        if not keep.any():
            continue
        pieces = [(lo, 0.0), (0.0, hi)] if lo < 0 < hi else [(lo, hi)]
        for a, c in pieces:
            base = min(max(0.0, a), c)
            sign = 1.0 if a >= 0 else -1.0
            extent = c - a
            scale = extent if np.isfinite(extent) else _nominal(column)
            out.append(Target(entry.mesh, column, a, c, base, sign, scale,
                              entry.coord_index[keep], disp[keep] * (sign * scale),
                              _piece_name(name, a, c, len(pieces) * n_int > 1)))
    return out


def _piece_name(name: str, lo: float, hi: float, several: bool) -> str:
    """A target's name: the FAP's, with its piece when the table has several."""
    if not several:
        return name
    if lo < 0 and hi == 0 and not np.isfinite(lo):
        return f"{name}-"
    if lo == 0 and not np.isfinite(hi):
        return f"{name}+"
    return f"{name} {lo:g}..{hi:g}"


def _unique_names(targets: list[Target]) -> None:
    """Number repeated target names on one mesh (two tables of one FAP)."""
    seen: dict[str, int] = {}
    for i, t in enumerate(targets):
        count = seen.get(t.name, 0)
        seen[t.name] = count + 1
        if count:
            object.__setattr__(targets[i], "name", f"{t.name} #{count + 1}")
