"""Descriptions of the codec's files (``facecast info``): for each format, a describer that
returns the facts as a dict of JSON values and a text function that makes the lines for people
from that dict (so the two never disagree).

A describer reads a ``facecast.codec.formats.Source`` (a file, or bytes from a stream); the
registry adds the ``file`` and ``format`` keys to what it returns.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from facecast.errors import FacecastError, FapFormatWarning
from facecast.mpeg4.faps import FAPS, GROUP_NAMES

if TYPE_CHECKING:
    from facecast.codec.formats import Source

Facts = dict[str, Any]


def _head(facts: Facts) -> list[str]:
    return [f"file:      {facts['file']}", f"kind:      {facts['kind']}"]


def finite(value: float) -> float | None:
    """A number for JSON: None for infinity or NaN (JSON has neither)."""
    value = float(value)
    return value if math.isfinite(value) else None


# ---------------------------------------------------------------------------------- .fap
def describe_fap(source: Source) -> Facts:
    """What an ASCII .fap file holds: header, warnings, active FAPs per group, min/max per FAP."""
    from facecast.codec.fap_text import parse_fap

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FapFormatWarning)
        seq = parse_fap(source.data(), source.name)
    active = set(seq.active_faps().tolist())
    groups = []
    for group, gname in GROUP_NAMES.items():
        members = [f.number for f in FAPS if f.group == group]
        groups.append({"group": group, "name": gname, "faps": len(members),
                       "active": [n for n in members if n in active]})
    faps = []
    for number in sorted(active):
        f = FAPS[number - 1]
        present = seq.mask[:, number - 1]
        if number in (1, 2):  # the two selections of the viseme or the expression
            col = (seq.visemes[present][:, [0, 1]] if number == 1
                   else seq.expressions[present][:, [0, 2]])
            lo, hi = [int(v) for v in col.min(axis=0)], [int(v) for v in col.max(axis=0)]
        else:
            col = seq.values[present, number - 1]
            lo, hi = float(col.min()), float(col.max())
        faps.append({"number": number, "name": f.name, "unit": f.fapu or None,
                     "frames": int(present.sum()), "min": lo, "max": hi})
    return {"kind": "ASCII FAP file", "version": seq.version, "name": seq.name,
            "fps": seq.fps, "frames": seq.n_frames, "duration": seq.duration,
            "warnings": [str(w.message) for w in caught], "active_faps": sorted(active),
            "groups": groups, "faps": faps}


def _fap_value(number: int, value: Any) -> str:
    if number in (1, 2):
        return f"{'ve'[number - 1]}{value[0]}/{value[1]}"
    return f"{value:g}"


def fap_text(facts: Facts) -> list[str]:
    """The lines of an ASCII .fap file's description."""
    out = _head(facts) + [
        f"version:   {facts['version']}",
        f"name:      {facts['name']}",
        f"fps:       {facts['fps']:g}",
        f"frames:    {facts['frames']}",
        f"duration:  {facts['duration']:.3f} s",
    ]
    out += [f"warning:   {w}" for w in facts["warnings"]]
    out.append(f"active FAPs: {len(facts['active_faps'])} of 68")
    for g in facts["groups"]:
        on = g["active"]
        out.append(f"  group {g['group']:2d} {g['name']:<36s} {len(on):2d}/{g['faps']:<2d} "
                   + (" ".join(map(str, on)) if on else "-"))
    if facts["faps"]:
        out.append("  fap  name                      unit   frames        min        max")
    for f in facts["faps"]:
        lo, hi = _fap_value(f["number"], f["min"]), _fap_value(f["number"], f["max"])
        out.append(f"  {f['number']:3d}  {f['name']:<25s} {f['unit'] or '-':<6s} "
                   f"{f['frames']:6d} {lo:>10s} {hi:>10s}")
    return out


# ---------------------------------------------------------------------------------- .fba
def _plain_frames(data: bytes, name: str):
    """The decoded sequence of a plain stream and, per decoded frame or DCT segment, (first
    frame, frames, intra, after a plane start code)."""
    from facecast.codec.fba import decode_fba
    from facecast.codec.fba.bits import START_CODE_PREFIX
    from facecast.codec.fba.syntax import PLANE_START_CODES

    events = []
    seq = decode_fba(data, name, trace=events.append)
    rows = []
    for e in events:
        at = e.start >> 3
        plane = (e.start % 8 == 0 and at >= 4 and data[at - 4:at - 1] == START_CODE_PREFIX
                 and data[at - 1] in PLANE_START_CODES)
        rows.append((e.index, e.frames, e.intra, plane))
    return seq, rows


def describe_fba(source: Source) -> Facts:
    """What an .fba bitstream holds: coding, rate, frames, size, bitrate, FAPs, quantiser,
    intra frames, plane start codes, segments and layers."""
    from facecast.codec.fba import decode_fba
    from facecast.codec.fba import describe_fba as stream_header
    from facecast.codec.fba.syntax import CODING_DCT

    data = source.data()
    info = stream_header(data, source.name)
    facts: Facts = {"kind": "MPEG-4 FAP bitstream (FBA, face only)"}
    if info.coding == "scalable":
        seq = decode_fba(data, source.name)
        layers = [{"marker": lay.marker, "region": lay.code, "level": lay.level,
                   "temporal": lay.temporal,
                   "coding": "dct" if lay.coding == CODING_DCT else "arithmetic"}
                  for lay in info.layers]
        structure: Facts = {
            "layout": "scalable", "layers": layers, "segment_frames": info.segment_frames,
            "segments": math.ceil((info.total_frames or 0) / info.segment_frames),
            "temporal_layers": info.temporal_layers, "intra_period": None, "intra_frames": None,
            "plane_start_codes": 0, "plane_start_frames": []}
    else:
        seq, rows = _plain_frames(data, source.name)
        intra = [first for first, _, is_intra, _ in rows if is_intra]
        structure = {
            "layout": "plain", "layers": [], "segment_frames": None,
            "segments": len(rows) if info.coding == "dct" else None,
            "temporal_layers": None, "intra_period": _period(intra, seq.n_frames),
            "intra_frames": intra, "plane_start_codes": sum(1 for row in rows if row[3]),
            "plane_start_frames": [first for first, _, _, plane in rows if plane]}
    duration = seq.duration
    coding = info.coding
    if coding == "scalable":  # the layout is "layout"; the coding is that of its layers
        coding = "dct" if any(lay["coding"] == "dct" for lay in structure["layers"]) \
            else "arithmetic"
    facts.update({
        "coding": coding, "fps": seq.fps, "frames": seq.n_frames, "duration": duration,
        "size": len(data),
        "bitrate": len(data) * 8 / duration / 1000 if duration > 0 else 0.0,
        "active_faps": seq.active_faps().tolist(), "fap_quant": info.fap_quant, **structure})
    return facts


def _period(intra: list[int], frames: int) -> int | None:
    """Frames between intra frames when they are evenly spaced from frame 0 (0: the first
    frame only); None otherwise."""
    if not intra or intra[0] != 0:
        return None
    if len(intra) == 1:
        return 0
    period = intra[1]
    return period if intra == list(range(0, frames, period)) else None


def _frame_list(frames: list[int], most: int = 12) -> str:
    shown = " ".join(map(str, frames[:most]))
    return shown + (f" ... ({len(frames)} in all)" if len(frames) > most else "")


def fba_text(facts: Facts) -> list[str]:
    """The lines of an .fba bitstream's description."""
    coding = {"arithmetic": "predictive (arithmetic)", "scalable": "predictive (arithmetic)",
              "dct": "DCT (facecast's DCT profile)"}[facts["coding"]]
    layers = facts["layers"]
    if facts["layout"] == "scalable":
        if any(lay["coding"] == "dct" for lay in layers):
            coding = "DCT (facecast's DCT profile) in the low-level layers, FAP 1/2 predictive"
        layout = (f"{len(layers)} (scalable layout: "
                  + " ".join(lay["marker"].replace(" ", "/") for lay in layers) + ")")
    else:
        layout = "1 (plain layout)"
    active = facts["active_faps"]
    out = _head(facts) + [
        f"coding:    {coding}",
        f"fps:       {facts['fps']:g}",
        f"frames:    {facts['frames']}",
        f"duration:  {facts['duration']:.3f} s",
        f"size:      {facts['size']} bytes",
        f"bitrate:   {facts['bitrate']:.3f} kbit/s",
        f"active FAPs: {len(active)} of 68 ({' '.join(map(str, active)) or '-'})",
        f"quantiser: fap_quant {facts['fap_quant']}",
    ]
    if facts["layout"] == "scalable":
        temporal = facts["temporal_layers"]
        out.append(f"segments:  {facts['segments']} of at most {facts['segment_frames']} frames "
                   f"(a unit per layer and segment), {temporal} temporal layer"
                   + ("s (even frames base, odd frames enhancement)" if temporal > 1 else ""))
    else:
        period, intra = facts["intra_period"], facts["intra_frames"]
        if facts["coding"] == "dct":
            out.append(f"segments:  {facts['segments']} DCT segments")
        elif period == 0:
            out.append("intra:     the first frame only")
        elif period is not None:
            out.append(f"intra:     every {period} frames ({len(intra)} intra frames)")
        else:
            out.append(f"intra:     frames {_frame_list(intra)}")
        planes = facts["plane_start_codes"]
        unit = "segment" if facts["coding"] == "dct" else "frame"
        every = planes == (facts["segments"] if unit == "segment" else facts["frames"])
        if planes == 0:
            out.append("planes:    no plane start code")
        else:
            out.append(f"planes:    {planes} plane start code{'s' if planes > 1 else ''}"
                       + (f" (one before every {unit}: the layout encode --gbsd writes, cut "
                          "into gBSD units there)" if every else
                          f" (before {unit}s {_frame_list(facts['plane_start_frames'])})"))
    out.append(f"layers:    {layout}")
    return out


# ---------------------------------------------------------------------------------- gBSD
def describe_gbsd(source: Source) -> Facts:
    """What a gBSD holds: its stream, addressing, units, parameters and layers."""
    from collections import Counter

    from facecast.codec.gbsd import GBSD_NS, GBSD_NS_2003
    from facecast.xml_safety import parse_xml_bytes

    root = parse_xml_bytes(source.data(), source.name, what="gBSD").getroot()
    units = [el for ns in (GBSD_NS, GBSD_NS_2003) for el in root.iter(f"{{{ns}}}gBSDUnit")]
    params = [el for ns in (GBSD_NS, GBSD_NS_2003) for el in root.iter(f"{{{ns}}}Parameter")]
    if not units:
        raise FacecastError(f"{source.name}: no gBSDUnit: this is not a gBSD")
    desc = next((el for el in root.iter() if el.get("addressUnit")), root)
    labels = Counter(u.get("syntacticalLabel") or "-" for u in units)
    layers = sorted({" ".join(t for t in (u.get("marker") or "").split() if t[0] in "RLT")
                     for u in units if (u.get("marker") or "").startswith("R")})
    covered = sum(int(u.get("length") or 0) for u in units
                  if u.getparent() is desc and u.get("length"))
    return {
        "kind": "MPEG-21 DIA gBSD (generic bitstream syntax description)",
        "stream": desc.get("bitstreamURI"), "address_unit": desc.get("addressUnit"),
        "address_mode": desc.get("addressMode") or "Absolute", "units": len(units),
        "described": covered,
        "labels": [{"label": label, "units": count} for label, count in labels.most_common()],
        "parameters": {p.get("name"): "".join(p.itertext()).strip() for p in params},
        "layers": layers}


def gbsd_text(facts: Facts) -> list[str]:
    """The lines of a gBSD's description."""
    out = _head(facts) + [
        f"stream:    {facts['stream'] or '-'}",
        f"address:   {facts['address_unit']}, {facts['address_mode']}",
        f"units:     {facts['units']} ({facts['described']} "
        f"{facts['address_unit'] or 'byte'}s described)",
    ]
    out += [f"  {row['units']:5d}  {row['label']}" for row in facts["labels"]]
    out.append("parameters: " + (", ".join(f"{k}={v}" for k, v in facts["parameters"].items())
                                 or "none"))
    layers = facts["layers"]
    out.append(f"layers:    {len(layers)}" + (f" ({', '.join(layers)})" if layers
                                                else " (units of frames, no scalable layers)"))
    return out


# ---------------------------------------------------------------------------------- faces
def mesh_rows(meshes) -> list[Facts]:
    """Each mesh's name, vertex and triangle counts and what it carries, as JSON values."""
    return [{"name": m.name, "vertices": m.n_vertices, "triangles": m.n_faces,
             "colours": m.colors is not None, "uv": m.uv is not None,
             "texture": getattr(m, "texture", None) or None} for m in meshes]


def mesh_lines(rows: list[Facts], extra=None) -> list[str]:
    """One line per mesh: name, vertices, triangles, then what it carries (or ``extra(row)``)."""
    out = []
    for row in rows:
        if extra is not None:
            tail = extra(row)
        else:
            have = [k for k in ("colours", "uv") if row[k]]
            if row["texture"]:
                have.append(f"texture {row['texture']}")
            tail = f"  ({', '.join(have)})" if have else ""
        out.append(f"  {row['name']:<12s} {row['vertices']:8d} vertices {row['triangles']:8d} "
                   f"triangles{tail}")
    return out


def describe_face(source: Source) -> Facts:
    """What a face definition holds: meshes, feature points, FAPU and animation tables."""
    from facecast.codec.face_xml import face_from_xml

    face = face_from_xml(source.data(), source.name, base_dir=source.folder)
    try:
        fapu, fapu_error = {k: float(v) for k, v in face.fapu.as_dict().items()}, None
    except FacecastError as exc:
        fapu, fapu_error = None, str(exc)
    return {
        "kind": "face definition (FDP)", "name": face.name,
        "meshes": mesh_rows(face.meshes.values()), "vertices": face.n_vertices,
        "triangles": face.n_faces, "feature_points": len(face.feature_points),
        "missing_feature_points": face.missing_feature_points(), "fapu": fapu,
        "fapu_error": fapu_error, "table_faps": sorted({t.fap for t in face.tables}),
        "face_def_meshes": sum(len(t.meshes) for t in face.tables),
        "face_def_transforms": sum(len(t.transforms) for t in face.tables),
        "visemes": len(face.visemes), "expressions": len(face.expressions)}


def face_text(facts: Facts) -> list[str]:
    """The lines of a face definition's description."""
    out = _head(facts) + [f"name:      {facts['name']}", f"meshes:    {len(facts['meshes'])}"]
    out += mesh_lines(facts["meshes"])
    out.append(f"total:     {facts['vertices']} vertices, {facts['triangles']} triangles")
    missing = facts["missing_feature_points"]
    out.append(f"feature points: {facts['feature_points']} of 84"
               + (f" (missing: {' '.join(missing)})" if missing else ""))
    if facts["fapu"] is not None:
        out.append("FAPU:      " + "  ".join(f"{k}={v:.6g}" for k, v in facts["fapu"].items()))
    else:
        out.append(f"FAPU:      not computable ({facts['fapu_error']})")
    return out + table_lines(facts)


def table_lines(facts: dict) -> list[str]:
    """The animation tables' and high-level definitions' lines of a face's description."""
    out = [f"animation tables: {len(facts['table_faps'])} FAPs, {facts['face_def_meshes']} "
           f"FaceDefMesh, {facts['face_def_transforms']} FaceDefTransform entries"]
    if facts["visemes"] or facts["expressions"]:
        out.append(f"high-level definitions: {facts['visemes']} visemes, "
                   f"{facts['expressions']} expressions")
    return out


# ---------------------------------------------------------------------------------- meshes
def _mesh_suffix(source: Source) -> str:
    """A mesh's file type: its suffix, or for a stream what its first bytes say."""
    if source.path is not None:
        return source.path.suffix.lower()
    head = source.head(64)
    return ".glb" if head.startswith(b"glTF") else ".ply" if head.startswith(b"ply") \
        else ".gltf"


def load_mesh_source(source: Source) -> list:
    """Every triangle mesh of a mesh file (or of mesh bytes from a stream: glTF, GLB or PLY,
    which say what they are); errors name the source."""
    import tempfile

    from facecast.codec.mesh_files import MeshFileError, load_meshes

    try:
        if source.path is not None:
            return load_meshes(source.path)
        suffix = _mesh_suffix(source)  # trimesh reads files: a private copy of the bytes
        with tempfile.TemporaryDirectory(prefix="facecast-") as folder:
            copy = Path(folder) / f"{source.name}{suffix}"
            copy.write_bytes(source.data())
            return load_meshes(copy)
    except MeshFileError as exc:
        raise MeshFileError(f"{source.name}: {exc}") from None


def describe_mesh(source: Source) -> Facts:
    """What a mesh file holds: each mesh's vertices and triangles, and the bounds."""
    import numpy as np

    meshes = load_mesh_source(source)
    points = np.concatenate([m.vertices for m in meshes]) if meshes else np.zeros((0, 3))
    bounds = None
    if len(points):
        lo, hi = points.min(axis=0), points.max(axis=0)
        bounds = {a: [float(lo[i]), float(hi[i])] for i, a in enumerate("xyz")}
    return {"kind": f"mesh file ({_mesh_suffix(source).lstrip('.')})",
            "meshes": mesh_rows(meshes), "bounds": bounds}


def mesh_text(facts: Facts) -> list[str]:
    """The lines of a mesh file's description."""
    out = _head(facts) + [f"meshes:    {len(facts['meshes'])}"]
    out += mesh_lines(facts["meshes"])
    if facts["bounds"]:
        out.append("bounds:    " + "  ".join(f"{a} {lo:.6g}..{hi:.6g}"
                                             for a, (lo, hi) in facts["bounds"].items()))
    return out
