"""``facecast gltf``: an animation on a face as a binary glTF 2.0 file (.glb), for three.js,
Blender, Unity and Unreal."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from facecast.cli.common import (
    STDIO,
    add_quiet,
    check_outputs,
    face_with_tables,
    output,
    read_animation,
    shown,
    write_output,
)
from facecast.errors import FacecastError, OptionError

__all__ = ["register", "run"]

#: The default face's triangle budget when no --face is given.
DEFAULT_TRIANGLES = 10_000


def run(args: argparse.Namespace) -> int:
    """Write an animation on a face as a .glb (morph targets or baked vertices)."""
    say = output(args, data_on_stdout=os.fspath(args.output) == STDIO).say
    from facecast.interop.gltf import export_gltf

    if args.face is None and args.level is not None:
        raise OptionError("level", "goes with --face FACE.fdp (a .fdp stream has levels)",
                          args.level)
    if args.face is not None and args.triangles is not None:
        raise OptionError("triangles", "sizes the default face, used when no --face is given",
                          str(args.triangles))
    inputs = [args.animation] + ([args.face] if args.face is not None else [])
    check_outputs([args.output], inputs)
    seq = read_animation(args.animation)
    if seq.n_frames == 0:
        raise FacecastError(f"{args.animation}: the animation has no frame")
    if args.face is None:
        from facecast.animation.fat import build_fat
        from facecast.model.default_face import default_face

        triangles = DEFAULT_TRIANGLES if args.triangles is None else args.triangles
        if triangles < 1:
            raise OptionError("triangles", "must be at least 1", str(triangles))
        face, _ = build_fat(default_face(triangles))
        where = "the default face"
        root = None
    else:
        face = face_with_tables(args.face, level=args.level)
        where = str(args.face)
        root = Path(args.face).parent
    data = export_gltf(seq, face, args.mode, args.blendshapes, texture_root=root)
    write_output(args.output, data)
    what = "the 52 ARKit blendshapes" if args.blendshapes else (
        "morph targets and node rotations" if args.mode == "morph" else
        "the engine's vertices at every frame")
    say(f"wrote {shown(args.output)}  ({len(data) / 1000:,.1f} KB: {seq.n_frames} frames at "
        f"{seq.fps:g} fps on {where}, {face.n_faces} triangles, as {what})")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``gltf`` subcommand."""
    p = sub.add_parser("gltf", help="write an animation on a face as glTF 2.0 (.glb)",
                       description="Write a .fap or .fba animation on a face as a binary glTF "
                       "2.0 file (.glb) that three.js, Blender, Unity and Unreal play: morph "
                       "targets from the face's animation tables with the eyes, jaw-carried "
                       "parts and head as node rotations (--mode morph), or the deformation "
                       "engine's vertices at every frame (--mode baked); --blendshapes arkit "
                       "gives the meshes ARKit's 52 named shapes instead.")
    p.add_argument("animation", metavar="ANIM", help="the animation (.fap or .fba)")
    p.add_argument("--face", metavar="FACE.xml", help="the face definition (or a .fdp "
                   "stream; default: the built-in default face)")
    p.add_argument("--level", metavar="N",
                   help="with a .fdp face: the level to use, by index (0 is the coarsest) or "
                   "triangle count (default: the finest)")
    p.add_argument("--triangles", type=int, metavar="N",
                   help=f"without --face: the default face's triangles (default "
                   f"{DEFAULT_TRIANGLES:,})")
    p.add_argument("-o", "--output", required=True, metavar="OUT.glb",
                   help="the .glb to write (- for standard output)")
    p.add_argument("--mode", choices=("morph", "baked"), default="morph",
                   help="morph: morph targets and node rotations from the tables (small, "
                   "exact at the frames); baked: the engine's vertices per frame as one-hot "
                   "morph targets (default morph)")
    p.add_argument("--blendshapes", choices=("arkit",),
                   help="arkit: 52 morph targets named as ARKit names them, driven by the "
                   "weights the FAP mapping gives (with --mode morph)")
    add_quiet(p)
    p.set_defaults(func=run)
