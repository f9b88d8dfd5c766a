"""``facecast fat``: a face definition with automatic animation tables from meshes and
feature points."""

from __future__ import annotations

import argparse
from pathlib import Path

from facecast.cli.common import add_quiet, no_stdio, note, output
from facecast.errors import FacecastError, FaceDefinitionError


def run(args: argparse.Namespace) -> int:
    """Build a face definition with automatic animation tables from meshes and feature points."""
    say = output(args).say  # progress lines: none with --quiet
    no_stdio(args.output)
    from facecast.animation.fat import build_fat
    from facecast.codec.face_xml import write_face
    from facecast.codec.feature_point_file import read_feature_points
    from facecast.codec.mesh_files import MeshFileError, load_meshes
    from facecast.model.face_model import FaceModel

    meshes = []
    for name in args.mesh:
        try:
            meshes += load_meshes(name)
        except MeshFileError as exc:
            raise FacecastError(f"{name}: {exc}") from None
    names = [m.name for m in meshes]
    skin = args.skin or ("skin" if "skin" in names else
                         max(meshes, key=lambda m: m.n_faces).name)
    if skin not in names:
        raise FacecastError(f"--skin {skin!r}: the meshes are {', '.join(names)}")
    points = read_feature_points(args.points, default_mesh=skin,
                                 meshes={m.name: m.n_vertices for m in meshes})
    face = FaceModel(meshes, points, name=args.name or Path(args.mesh[0]).stem)
    try:
        _ = face.fapu
    except FaceDefinitionError as exc:  # every point the FAPU lack, in the points' file
        raise FaceDefinitionError(f"{exc.message} (bind them in the feature point file)",
                                  args.points) from None
    face, report = build_fat(face)
    write_face(face, args.output)
    say(f"wrote {args.output}  ({len(face.meshes)} meshes, {face.n_vertices} vertices, "
        f"{len(face.feature_points)} feature points, tables for {len(report.built)} FAPs)")
    unbound = face.missing_feature_points()
    if unbound:
        note(f"{args.points} binds {len(face.feature_points)} of the "
             f"{len(face.feature_points) + len(unbound)} feature points; not bound: "
             f"{', '.join(unbound)}")
    reasons: dict[str, list[int]] = {}
    for fap, why in sorted(report.skipped.items()):
        reasons.setdefault(why, []).append(fap)
    for why, faps in reasons.items():
        note(f"no table for FAP{'s' if len(faps) > 1 else ''} "
             f"{', '.join(str(f) for f in faps)}: {why}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``fat`` subcommand."""
    p = sub.add_parser("fat", help="build a face definition with automatic animation tables",
                       description="Build a face definition (.xml) from meshes and a feature "
                       "point file, with animation tables computed from them.")
    p.add_argument("mesh", nargs="+", metavar="MESH",
                   help="mesh files (OBJ, PLY, glTF, GLB); scene nodes become named meshes")
    p.add_argument("--points", required=True, metavar="POINTS",
                   help="feature point file: 'ID [MESH] VERTEX' lines, or JSON")
    p.add_argument("-o", "--output", required=True, metavar="FACE.xml")
    p.add_argument("--skin", help="name of the skin mesh (default: 'skin', else the largest)")
    p.add_argument("--name", help="name of the face")
    add_quiet(p)
    p.set_defaults(func=run)
