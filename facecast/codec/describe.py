"""Descriptions of the codec's files for people (``facecast info``): one function per format."""

from __future__ import annotations

import warnings
from pathlib import Path

from facecast.errors import FacecastError, FapFormatWarning
from facecast.mpeg4.faps import FAPS, GROUP_NAMES


def describe_fap(path: Path) -> list[str]:
    """What an ASCII .fap file holds: header, warnings, active FAPs per group, min/max per FAP."""
    from facecast.codec.fap_text import read_fap

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FapFormatWarning)
        seq = read_fap(path)
    out = [
        f"file:      {path}",
        "kind:      ASCII FAP file",
        f"version:   {seq.version}",
        f"name:      {seq.name}",
        f"fps:       {seq.fps:g}",
        f"frames:    {seq.n_frames}",
        f"duration:  {seq.duration:.3f} s",
    ]
    out += [f"warning:   {w.message}" for w in caught]
    active = set(seq.active_faps().tolist())
    out.append(f"active FAPs: {len(active)} of 68")
    for group, gname in GROUP_NAMES.items():
        members = [f.number for f in FAPS if f.group == group]
        on = [n for n in members if n in active]
        out.append(f"  group {group:2d} {gname:<36s} {len(on):2d}/{len(members):<2d} "
                   + (" ".join(map(str, on)) if on else "-"))
    if active:
        out.append("  fap  name                      unit   frames        min        max")
    for number in sorted(active):
        f = FAPS[number - 1]
        present = seq.mask[:, number - 1]
        if number == 1:
            col = seq.visemes[present]
            lo = f"v{col[:, 0].min()}/{col[:, 1].min()}"
            hi = f"v{col[:, 0].max()}/{col[:, 1].max()}"
        elif number == 2:
            col = seq.expressions[present]
            lo = f"e{col[:, 0].min()}/{col[:, 2].min()}"
            hi = f"e{col[:, 0].max()}/{col[:, 2].max()}"
        else:
            col = seq.values[present, number - 1]
            lo, hi = f"{col.min():g}", f"{col.max():g}"
        out.append(f"  {number:3d}  {f.name:<25s} {f.fapu or '-':<6s} {int(present.sum()):6d} "
                   f"{lo:>10s} {hi:>10s}")
    return out


def describe_fba_file(path: Path) -> list[str]:
    """What an .fba bitstream holds: coding, rate, frames, size, bitrate, FAPs, layers."""
    from facecast.codec.fba import decode_fba, describe_fba
    from facecast.errors import BitstreamError

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BitstreamError(f"cannot read: {exc.strerror or exc}", path) from None
    seq = decode_fba(data, path)  # frames and FAPs need the payload; the rest is the header's
    info = describe_fba(data, path)
    size = len(data)
    coding = {"arithmetic": "predictive (arithmetic)", "scalable": "predictive (arithmetic)",
              "dct": "DCT (facecast's DCT profile)"}[info.coding]
    if info.coding == "scalable":
        if any(lay.coding for lay in info.layers):
            coding = "DCT (facecast's DCT profile) in the low-level layers, FAP 1/2 predictive"
        layout = (f"{len(info.layers)} (scalable layout: "
                  + " ".join(lay.marker.replace(" ", "/") for lay in info.layers) + ")")
    else:
        layout = "1 (plain layout)"
    duration = seq.duration
    rate = size * 8 / duration / 1000 if duration > 0 else 0.0
    active = seq.active_faps()
    return [
        f"file:      {path}",
        "kind:      MPEG-4 FAP bitstream (FBA, face only)",
        f"coding:    {coding}",
        f"fps:       {seq.fps:g}",
        f"frames:    {seq.n_frames}",
        f"duration:  {duration:.3f} s",
        f"size:      {size} bytes",
        f"bitrate:   {rate:.3f} kbit/s",
        f"active FAPs: {len(active)} of 68 ({' '.join(map(str, active)) or '-'})",
        f"layers:    {layout}",
    ]


def describe_gbsd(path: Path) -> list[str]:
    """What a gBSD holds: its stream, addressing, units, parameters and layers."""
    from collections import Counter

    from facecast.codec.gbsd import GBSD_NS, GBSD_NS_2003
    from facecast.xml_safety import parse_xml_bytes

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FacecastError(f"{path}: cannot read: {exc.strerror or exc}") from None
    root = parse_xml_bytes(data, path, what="gBSD").getroot()
    units = [el for ns in (GBSD_NS, GBSD_NS_2003) for el in root.iter(f"{{{ns}}}gBSDUnit")]
    params = [el for ns in (GBSD_NS, GBSD_NS_2003) for el in root.iter(f"{{{ns}}}Parameter")]
    if not units:
        raise FacecastError(f"{path}: no gBSDUnit: this is not a gBSD")
    desc = next((el for el in root.iter() if el.get("addressUnit")), root)
    labels = Counter(u.get("syntacticalLabel") or "-" for u in units)
    layers = sorted({" ".join(t for t in (u.get("marker") or "").split() if t[0] in "RLT")
                     for u in units if (u.get("marker") or "").startswith("R")})
    covered = sum(int(u.get("length") or 0) for u in units
                  if u.getparent() is desc and u.get("length"))
    out = [
        f"file:      {path}",
        "kind:      MPEG-21 DIA gBSD (generic bitstream syntax description)",
        f"stream:    {desc.get('bitstreamURI') or '-'}",
        f"address:   {desc.get('addressUnit')}, {desc.get('addressMode') or 'Absolute'}",
        f"units:     {len(units)} ({covered} {desc.get('addressUnit') or 'byte'}s described)",
    ]
    out += [f"  {count:5d}  {label}" for label, count in labels.most_common()]
    out.append("parameters: " + ", ".join(f"{p.get('name')}={''.join(p.itertext()).strip()}"
                                          for p in params))
    out.append(f"layers:    {len(layers)}" + (f" ({', '.join(layers)})" if layers else ""))
    return out


def describe_face(path: Path) -> list[str]:
    """What a face definition holds: meshes, feature points, FAPU and animation tables."""
    from facecast.codec.face_xml import read_face

    face = read_face(path)
    out = [
        f"file:      {path}",
        "kind:      face definition (FDP)",
        f"name:      {face.name}",
        f"meshes:    {len(face.meshes)}",
    ]
    for mesh in face.meshes.values():
        extra = []
        if mesh.colors is not None:
            extra.append("colours")
        if mesh.uv is not None:
            extra.append("uv")
        if mesh.texture:
            extra.append(f"texture {mesh.texture}")
        out.append(f"  {mesh.name:<12s} {mesh.n_vertices:8d} vertices {mesh.n_faces:8d} triangles"
                   + (f"  ({', '.join(extra)})" if extra else ""))
    out.append(f"total:     {face.n_vertices} vertices, {face.n_faces} triangles")
    out.append(f"feature points: {len(face.feature_points)} of 84"
               + (f" (missing: {' '.join(face.missing_feature_points())})"
                  if face.missing_feature_points() else ""))
    try:
        units = face.fapu.as_dict()
        out.append("FAPU:      " + "  ".join(f"{k}={v:.6g}" for k, v in units.items()))
    except FacecastError as exc:
        out.append(f"FAPU:      not computable ({exc})")
    n_mesh = sum(len(t.meshes) for t in face.tables)
    n_tr = sum(len(t.transforms) for t in face.tables)
    faps = sorted({t.fap for t in face.tables})
    out.append(f"animation tables: {len(faps)} FAPs, {n_mesh} FaceDefMesh, "
               f"{n_tr} FaceDefTransform entries")
    if face.visemes or face.expressions:
        out.append(f"high-level definitions: {len(face.visemes)} visemes, "
                   f"{len(face.expressions)} expressions")
    return out




def describe_mesh(path: Path) -> list[str]:
    """What a mesh file holds: each mesh's vertices and triangles, and the bounds."""
    import numpy as np

    from facecast.codec.mesh_files import load_meshes

    meshes = load_meshes(path)
    out = [f"file:      {path}", f"kind:      mesh file ({path.suffix.lower().lstrip('.')})",
           f"meshes:    {len(meshes)}"]
    for mesh in meshes:
        extra = [name for name, have in (("colours", mesh.colors is not None),
                                         ("uv", mesh.uv is not None)) if have]
        out.append(f"  {mesh.name:<12s} {mesh.n_vertices:8d} vertices {mesh.n_faces:8d} triangles"
                   + (f"  ({', '.join(extra)})" if extra else ""))
    points = np.concatenate([m.vertices for m in meshes]) if meshes else np.zeros((0, 3))
    if len(points):
        lo, hi = points.min(axis=0), points.max(axis=0)
        out.append("bounds:    " + "  ".join(f"{a} {lo[i]:.6g}..{hi[i]:.6g}"
                                             for i, a in enumerate("xyz")))
    return out
