"""Automatic face animation tables (FAT) from the face definition alone (Garchery et al. 12.3.2).

FaceDefMesh entries come from the feature points' influence on the skin and tongue (see
``facecast.animation.influence``), one influence computation per displacement axis; rigid
parts get FaceDefTransform entries: eyeballs rotate about their centre, the lower teeth and the
tongue follow the jaw, and the whole head rotates about feature point 7.1.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from facecast.animation.influence import (
    Influence,
    distance_to_set,
    edge_graph,
    influence,
    smooth_weights,
    surface_distances,
)
from facecast.errors import FaceDefinitionError
from facecast.model.face_model import (
    FaceDefMesh,
    FaceDefTable,
    FaceDefTransform,
    FaceModel,
)
from facecast.mpeg4.faps import FAPS, Fap
from facecast.mpeg4.fapu import AU_RADIANS, Fapu
from facecast.mpeg4.feature_points import feature_point, group_points

#: The jaw FAPs (open, thrust, shift) move the whole lower jaw, not just feature point 2.1.
JAW_FAPS: tuple[int, ...] = (3, 14, 15)
#: Feature points carried by the jaw, with the share of its motion each one takes: the chin
#: and the lower lip fully, the lip corners half (they sit on the hinge of the mouth).
JAW_CARRIED: dict[str, float] = {
    "2.1": 1.0, "2.3": 1.0, "2.8": 1.0, "2.9": 1.0, "2.10": 1.0, "2.11": 1.0, "2.12": 1.0,
    "8.2": 1.0, "8.7": 1.0, "8.8": 1.0, "2.4": 0.5, "2.5": 0.5, "8.3": 0.5, "8.4": 0.5,
}
#: Points the jaw's weights are held at 0 on while they are smoothed (the upper lip).
JAW_HELD = ("2.2", "2.6", "2.7", "8.1", "8.5", "8.6", "8.9", "8.10")
#: The jaw's weights are diffused over this share of the mouth width (MW0); what falls below
#: the floor (a fraction of the jaw's travel, invisible) is cut off.
JAW_SMOOTHING = 0.2
JAW_FLOOR = 0.01
#: Eyelid FAPs follow the eyeball's surface: their tables have several intervals.
EYELID_FAPS: dict[int, str] = {19: "3.5", 20: "3.6", 21: "3.5", 22: "3.6"}
#: The outer upper eyelid point that closes with its FAP's inner one (no FAP moves it, so
#: alone it would pin the outer half of the upper lid). The lower lids keep 3.9/3.10 as
#: anchors: the lower lid is short, and its outer point's region reaches down the cheek,
#: which would turn about the eyeball too.
EYELID_OUTER: dict[int, str] = {19: "3.13", 20: "3.14"}
#: Each eyelid's margin, the line its sheet closes with: a corner, the FAP's point, a corner.
EYELID_MARGINS: dict[int, tuple[str, ...]] = {19: ("3.11", "3.1", "3.7"),
                                              20: ("3.8", "3.2", "3.12"),
                                              21: ("3.11", "3.3", "3.7"),
                                              22: ("3.8", "3.4", "3.12")}
#: A lid never moves its brow: at the share t = d_margin / (d_margin + d_brow) of the way from
#: its margin to the brow line of its side (surface distances), its sheet starts to fade, and
#: at the second share it has faded out (a half cosine between).
EYELID_BROW_FADE = (0.2, 0.5)
#: FAP values (in IRISD units) where the eyelid arc is sampled.
EYELID_BORDERS = np.array([-1024.0, -512.0, -256.0, 0.0, 128.0, 256.0, 384.0, 512.0, 640.0,
                           768.0, 896.0, 1024.0, 1280.0])
#: A closing eyelid keeps this far from the eyeball's centre, in eyeball radii.
LID_CLEARANCE = 1.04
HEAD_FAPS: tuple[int, ...] = (48, 49, 50)
#: No feature point reaches further along the surface than this many eye separations.
MAX_REACH_ES = 1.0
EYEBALL_ROTATIONS: dict[int, str] = {23: "3.5", 24: "3.6", 25: "3.5", 26: "3.6"}
EYEBALL_THRUSTS: dict[int, str] = {27: "3.5", 28: "3.6"}
PUPIL_FAPS: dict[int, str] = {29: "3.5", 30: "3.6"}
TONGUE_ROLL = 47
_AXES = "xyz"


@dataclass(frozen=True)
class FatReport:
    """What the automatic construction did: FAPs with tables, and FAPs it had to leave out."""

    built: tuple[int, ...]
    kept_user: tuple[int, ...]
    skipped: dict[int, str]


def build_fat(face: FaceModel, keep_user: bool = True) -> tuple[FaceModel, FatReport]:
    """The face with automatic animation tables; hand-tuned ('user') tables are kept."""
    user = [t for t in face.tables if t.origin == "user"] if keep_user else []
    user_faps = {t.fap for t in user}
    auto, skipped = fat_tables(face, exclude=user_faps)
    from facecast.animation.high_level import default_expressions, default_visemes

    out = FaceModel(face.meshes.values(), face.feature_points, [*user, *auto],
                    visemes=face.visemes or default_visemes(),
                    expressions=face.expressions or default_expressions(), name=face.name)
    report = FatReport(tuple(sorted({t.fap for t in auto})), tuple(sorted(user_faps)), skipped)
    return out, report


def fat_tables(face: FaceModel, exclude: Iterable[int] = ()) -> tuple[list[FaceDefTable],
                                                                       dict[int, str]]:
    """Automatic FaceDefTables for every FAP 3..68 the face can support, and why others can't."""
    exclude = set(exclude)
    units = face.fapu
    builder = _Builder(face, units)
    tables: list[FaceDefTable] = []
    skipped: dict[int, str] = {}
    for f in FAPS[2:]:
        if f.number in exclude:
            continue
        try:
            table = builder.table(f)
        except _Skip as why:
            skipped[f.number] = str(why)
            continue
        tables.append(table)
    return tables, skipped


class _Skip(Exception):
    """A FAP the face cannot support (its feature point or mesh is missing)."""


def _fap_range(f: Fap) -> tuple[float, float]:
    top = float((f.i_range or 1000) * f.quant_step)
    return (0.0, top) if f.bidirectional is False else (-top, top)


def fit_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares sphere through points: centre and radius."""
    a = np.c_[2 * points, np.ones(len(points))]
    b = (points ** 2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    centre = sol[:3]
    radius = float(np.sqrt(max(sol[3] + centre @ centre, 0.0)))
    return centre, radius


class _Builder:
    """Caches the per-mesh distance fields and influence sets while tables are built."""

    def __init__(self, face: FaceModel, units: Fapu) -> None:
        self.face = face
        self.units = units.as_dict()
        self.fp_mesh = {fp: b.mesh for fp, b in face.feature_points.items()}
        self.skin = self._skin_name()
        self._graphs: dict[str, sp.csr_matrix] = {}
        self._distances: dict[str, tuple[list[str], np.ndarray, np.ndarray]] = {}
        self._influences: dict[tuple[str, str], Influence] = {}
        self._spheres: dict[str, tuple[np.ndarray, float]] = {}

    # -------------------------------------------------------------- meshes and roles
    def _skin_name(self) -> str:
        if "skin" in self.face.meshes:
            return "skin"
        counts: dict[str, int] = {}
        for mesh in self.fp_mesh.values():
            counts[mesh] = counts.get(mesh, 0) + 1
        if not counts:
            raise FaceDefinitionError("the face binds no feature point: no FAT can be built")
        return max(counts, key=counts.get)

    def _role_mesh(self, name: str, fps: tuple[str, ...]) -> str | None:
        if name in self.face.meshes:
            return name
        for fp in fps:
            mesh = self.fp_mesh.get(fp)
            if mesh and mesh != self.skin:
                return mesh
        return None

    def eye_mesh(self, pupil: str) -> str | None:
        """The eyeball mesh of the eye whose pupil is feature point 3.5 or 3.6."""
        mesh = self.fp_mesh.get(pupil)
        if mesh and mesh != self.skin:
            return mesh
        return self._role_mesh("left_eye" if pupil == "3.5" else "right_eye", ())

    def sphere(self, mesh: str) -> tuple[np.ndarray, float]:
        """Centre and radius fitted to a mesh (eyeballs)."""
        if mesh not in self._spheres:
            self._spheres[mesh] = fit_sphere(self.face.meshes[mesh].vertices)
        return self._spheres[mesh]

    # -------------------------------------------------------------- influence sets
    def _graph(self, mesh: str) -> sp.csr_matrix:
        if mesh not in self._graphs:
            m = self.face.meshes[mesh]
            self._graphs[mesh] = edge_graph(m.vertices, m.faces)
        return self._graphs[mesh]

    def _distance_field(self, mesh: str) -> tuple[list[str], np.ndarray, np.ndarray]:
        if mesh not in self._distances:
            m = self.face.meshes[mesh]
            used = np.zeros(m.n_vertices, dtype=bool)
            used[m.faces.ravel()] = True
            fps = [fp for fp, b in self.face.feature_points.items()
                   if b.mesh == mesh and used[b.vertex]]
            verts = np.array([self.face.feature_points[fp].vertex for fp in fps], dtype=np.int64)
            self._distances[mesh] = (fps, *surface_distances(self._graph(mesh), verts))
        return self._distances[mesh]

    def influence(self, mesh: str, axis: str) -> Influence:
        """Influence of the candidate set of one axis ('x', 'y', 'z') or of the jaw ('jaw')."""
        key = (mesh, axis)
        if key not in self._influences:
            fps, dist, pred = self._distance_field(mesh)
            chosen = [i for i, fp in enumerate(fps) if axis in _candidate_axes(fp)]
            names = tuple(fps[i] for i in chosen)
            verts = np.array([self.face.feature_points[fp].vertex for fp in names],
                             dtype=np.int64)
            self._influences[key] = influence(self.face.meshes[mesh].vertices, dist[chosen],
                                              verts, names, predecessors=pred[chosen],
                                              max_reach=MAX_REACH_ES * self.units["ES"] * 1024)
        return self._influences[key]

    def weights(self, mesh: str, axis: str, driven: dict[str, float]) -> np.ndarray:
        """Per-vertex weight of a FAP that moves the given feature points by the given shares."""
        inf = self.influence(mesh, axis)
        out = np.zeros(self.face.meshes[mesh].n_vertices)
        for fp, share in driven.items():
            if fp in inf.candidates:
                out += share * inf.column(fp).toarray().ravel()
        return out

    # -------------------------------------------------------------- tables
    def table(self, f: Fap) -> FaceDefTable:
        number = f.number
        if number in HEAD_FAPS:
            return self._head(f)
        if number in EYEBALL_ROTATIONS:
            return self._eyeball_rotation(f)
        if number in EYEBALL_THRUSTS:
            return self._eyeball_thrust(f)
        if number in PUPIL_FAPS:
            return self._pupil(f)
        if number == TONGUE_ROLL:
            return self._tongue_roll(f)
        fp = f.feature_points[0]
        mesh = self.fp_mesh.get(fp)
        if mesh is None:
            raise _Skip(f"feature point {fp} is not on the face")
        if f.direction is None:
            raise _Skip(f"FAP {number} has no direction of motion")
        direction = f.direction
        unit = self.units[f.fapu]
        axis = _AXES[int(np.argmax(np.abs(direction)))]
        if number in JAW_FAPS:
            return self._jaw(f, mesh, direction * unit)
        if number in EYELID_FAPS:
            return self._eyelid(f, mesh, unit)
        w = self.weights(mesh, axis, {fp: 1.0})
        return FaceDefTable(number, meshes=[_mesh_entry(mesh, w, direction * unit, f)])

    def _jaw(self, f: Fap, mesh: str, per_unit: np.ndarray) -> FaceDefTable:
        driven = {fp: share for fp, share in JAW_CARRIED.items() if self.fp_mesh.get(fp) == mesh}
        w = self.weights(mesh, "jaw", driven)
        # The jaw's region ends in a jump (from the lip corners across the cheeks) that a fine
        # mesh tears along: diffuse the weights over a fixed share of the mouth width, holding
        # the lip and chin points (the upper lip's at 0) where the standard puts them.
        # What the jaw carries whole (the lower lip, the chin) stays whole.
        held = [fp for fp in (*JAW_CARRIED, *JAW_HELD) if self.fp_mesh.get(fp) == mesh]
        m = self.face.meshes[mesh]
        # ... and the upper face stays still: from the lower eyelids up, and the nose.
        above = m.vertices[:, 1] > self.face.feature_point_position("3.3")[1] \
            if self.fp_mesh.get("3.3") == mesh else np.zeros(m.n_vertices, dtype=bool)
        if self.fp_mesh.get("9.15") == mesh and self.fp_mesh.get("9.1") == mesh:
            above |= ((m.vertices[:, 1] > self.face.feature_point_position("9.15")[1])
                      & (np.abs(m.vertices[:, 0] - self.face.feature_point_position("9.15")[0])
                         < abs(self.face.feature_point_position("9.1")[0]
                               - self.face.feature_point_position("9.15")[0])))
        fixed = np.union1d(
            np.array([self.face.feature_points[fp].vertex for fp in held], dtype=np.int64),
            np.flatnonzero((w >= 1.0 - 1e-9) | ((w <= 0.0) & above)))
        w = smooth_weights(m.vertices, m.faces, w, fixed, JAW_SMOOTHING * 1024 * self.units["MW"])
        w[w < JAW_FLOOR] = 0.0
        transforms = []
        for name, fps in (("lower_teeth", ("9.9", "9.11")), ("tongue", ("6.1", "6.2"))):
            part = self._role_mesh(name, fps)
            if part and part != mesh:
                transforms.append(FaceDefTransform(part, "translation", translation=per_unit))
        return FaceDefTable(f.number, meshes=[_mesh_entry(mesh, w, per_unit, f)],
                            transforms=transforms)

    def _eyelid(self, f: Fap, mesh: str, unit: float) -> FaceDefTable:
        """An eyelid slides over the eyeball: each vertex turns about the eyeball's horizontal
        axis by its weight times the angle that brings the feature point to value x IRISD."""
        fp = f.feature_points[0]
        eye = self.eye_mesh(EYELID_FAPS[f.number])
        # The lid moves as one sheet over the eye: its weights are raised (1 - (1 - w)^3
        # keeps 0 at the eye corners and 1 at the feature point) so the whole border closes;
        # raised, the small weights that reach the brow would drag it, so the sheet fades out
        # half-way from the margin to the brow line.
        w = self.weights(mesh, "y", {fp: 1.0})
        outer = EYELID_OUTER.get(f.number)
        if outer is not None and self.fp_mesh.get(outer) == mesh:
            w = np.maximum(w, self.weights(mesh, "y", {outer: 1.0}))
        w = 1.0 - (1.0 - np.clip(w, 0.0, 1.0)) ** 3
        w *= self._below_brows(f.number, mesh)
        idx = np.flatnonzero(w > 0)
        borders = EYELID_BORDERS
        start = self.face.feature_point_position(fp)
        sign = float(f.direction[1])  # -1: the upper lid closes downwards, +1: the lower lid up
        target_dy = borders * unit * sign  # the feature point's vertical travel at each border
        v = self.face.meshes[mesh].vertices[idx]
        if eye is None:  # no eyeball to slide over: a straight vertical path
            path = v[None, :, :] + w[idx][None, :, None] * np.outer(target_dy, [0, 1, 0])[:, None]
        else:
            centre, radius = self.sphere(eye)
            rel = start - centre
            r_yz = float(np.hypot(rel[1], rel[2]))
            phi0 = np.arctan2(rel[1], rel[2])
            # Turning by a about +x moves a point at elevation phi to phi - a.
            angle = phi0 - np.arcsin(np.clip((rel[1] + target_dy) / r_yz, -1.0, 1.0))
            a = angle[:, None] * w[idx][None, :]  # (borders, vertices)
            q = v - centre
            cos, sin = np.cos(a), np.sin(a)
            y = q[None, :, 1] * cos - q[None, :, 2] * sin
            z = q[None, :, 1] * sin + q[None, :, 2] * cos
            turned = np.stack([np.broadcast_to(q[:, 0], y.shape), y, z], axis=-1)
            # A lid that starts on the eyeball would sink into it (the iris bulges): as it
            # turns, push it out to just above the eyeball's surface.
            reach = np.linalg.norm(q, axis=1)
            lift = np.maximum(1.0, LID_CLEARANCE * radius / reach)[None, :]
            grow = np.clip(np.abs(a) / 0.15, 0.0, 1.0)
            path = centre + turned * (1.0 + (lift - 1.0) * grow)[:, :, None]
        # path: (borders, vertices, 3) positions; the table holds each interval's rate.
        rates = np.diff(path, axis=0) / np.diff(borders)[:, None, None]
        disp = np.transpose(rates, (1, 0, 2))
        return FaceDefTable(f.number, meshes=[FaceDefMesh(mesh, borders, idx, disp)])

    def _below_brows(self, number: int, mesh: str) -> np.ndarray:
        """Per-vertex factor that ends an eyelid's sheet before the brow of its side: 1 near
        the lid's margin, 0 near the brow line (see EYELID_BROW_FADE)."""
        margin = [fp for fp in EYELID_MARGINS[number] if self.fp_mesh.get(fp) == mesh]
        side = feature_point(EYELID_MARGINS[number][1]).side
        brows = [p.id for p in group_points(4)
                 if p.side == side and self.fp_mesh.get(p.id) == mesh]
        d_brow = self._line_distance(mesh, brows)
        d_lid = self._line_distance(mesh, margin)
        with np.errstate(invalid="ignore"):
            t = d_lid / (d_lid + d_brow)
        t = np.where(np.isnan(t), 1.0, t)  # reached from neither: not the lid's
        lo, hi = EYELID_BROW_FADE
        u = np.clip((t - lo) / (hi - lo), 0.0, 1.0)
        return 0.5 * (1.0 + np.cos(np.pi * u))

    def _line_distance(self, mesh: str, points: list[str]) -> np.ndarray:
        """Surface distance from every vertex to the line through feature points (the
        shortest paths joining them in order); inf everywhere without points."""
        fps, _, pred = self._distance_field(mesh)
        points = [fp for fp in points if fp in fps]
        if not points:
            return np.full(self.face.meshes[mesh].n_vertices, np.inf)
        line = [self.face.feature_points[points[0]].vertex]
        for a, b in zip(points, points[1:], strict=False):
            tree, here = pred[fps.index(a)], self.face.feature_points[b].vertex
            while here >= 0:  # back along a's shortest-path tree, from b to a
                line.append(int(here))
                here = tree[here]
        return distance_to_set(self._graph(mesh), np.unique(line))

    def _eyeball_rotation(self, f: Fap) -> FaceDefTable:
        eye = self.eye_mesh(EYEBALL_ROTATIONS[f.number])
        if eye is None:
            raise _Skip(f"no eyeball mesh for feature point {EYEBALL_ROTATIONS[f.number]}")
        centre, _ = self.sphere(eye)
        rotation = np.r_[f.direction, AU_RADIANS]
        return FaceDefTable(f.number, transforms=[
            FaceDefTransform(eye, "rotation", rotation=rotation, center=centre)])

    def _eyeball_thrust(self, f: Fap) -> FaceDefTable:
        eye = self.eye_mesh(EYEBALL_THRUSTS[f.number])
        if eye is None:
            raise _Skip(f"no eyeball mesh for feature point {EYEBALL_THRUSTS[f.number]}")
        return FaceDefTable(f.number, transforms=[
            FaceDefTransform(eye, "translation", translation=f.direction * self.units[f.fapu])])

    def _pupil(self, f: Fap) -> FaceDefTable:
        pupil = PUPIL_FAPS[f.number]
        eye = self.eye_mesh(pupil)
        if eye is None or pupil not in self.fp_mesh:
            raise _Skip(f"no eyeball mesh with pupil feature point {pupil}")
        centre, _ = self.sphere(eye)
        v = self.face.meshes[eye].vertices
        axis = self.face.feature_point_position(pupil) - centre
        axis /= np.linalg.norm(axis)
        q = v - centre
        along = q @ axis
        lateral = q - along[:, None] * axis
        rho = np.linalg.norm(lateral, axis=1)
        r_iris = self.units["IRISD"] * 1024.0 / 2.0
        r_pupil = r_iris / 3.0
        # Radius change per FAP unit: the diameter grows by one IRISD unit.
        gain = np.where(rho <= r_pupil, rho / r_pupil,
                        np.clip((r_iris - rho) / (r_iris - r_pupil), 0.0, 1.0))
        gain = np.where((along > 0) & (rho > 0), gain, 0.0)
        idx = np.flatnonzero(gain > 0)
        disp = (gain[idx, None] * self.units["IRISD"] / 2.0 * lateral[idx]
                / rho[idx, None])[:, None, :]
        lo, hi = _fap_range(f)
        return FaceDefTable(f.number, meshes=[FaceDefMesh(eye, [lo, hi], idx, disp)])

    def _tongue_roll(self, f: Fap) -> FaceDefTable:
        tongue = self._role_mesh("tongue", ("6.1", "6.2"))
        if tongue is None:
            raise _Skip("no tongue mesh")
        v = self.face.meshes[tongue].vertices
        mid = (self.face.feature_point_position("6.1")[0] if "6.1" in self.fp_mesh
               else float(v[:, 0].mean()))
        # Rolling the sides up by an angle a lifts a point at lateral distance s by s * a.
        lift = np.abs(v[:, 0] - mid) * AU_RADIANS
        idx = np.flatnonzero(lift > 0)
        disp = np.zeros((len(idx), 1, 3))
        disp[:, 0, 1] = lift[idx]
        lo, hi = _fap_range(f)
        return FaceDefTable(f.number, meshes=[FaceDefMesh(tongue, [lo, hi], idx, disp)])

    def _head(self, f: Fap) -> FaceDefTable:
        if "7.1" not in self.fp_mesh:
            raise _Skip("feature point 7.1 (centre of head rotation) is not on the face")
        pivot = self.face.feature_point_position("7.1")
        rotation = np.r_[f.direction, AU_RADIANS]
        return FaceDefTable(f.number, transforms=[
            FaceDefTransform(name, "rotation", rotation=rotation, center=pivot)
            for name in self.face.meshes])


def _candidate_axes(fp: str) -> set[str]:
    """The influence sets a feature point belongs to: the axes it moves along, 'jaw', or all
    of them as a fixed anchor when no translation FAP moves it."""
    axes = set()
    for f in FAPS[2:]:
        if fp in f.feature_points and f.motion == "translation" and f.number not in JAW_FAPS:
            axes.add(_AXES[int(np.argmax(np.abs(f.direction)))])
    if not axes:
        axes = set(_AXES)  # an anchor: it holds every direction still
    axes.add("jaw")  # every point: the jaw's carried points move, the others hold still
    return axes


def _mesh_entry(mesh: str, w: np.ndarray, per_unit: np.ndarray, f: Fap) -> FaceDefMesh:
    idx = np.flatnonzero(w > 0)
    disp = (w[idx, None] * per_unit[None, :])[:, None, :]
    lo, hi = _fap_range(f)
    return FaceDefMesh(mesh, [lo, hi], idx, disp)
