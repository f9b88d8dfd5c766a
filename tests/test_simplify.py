"""facecast.geometry.simplify: a 10k-triangle default face at a budget of 1000 triangles keeps
its feature points on vertices at their exact places, its eye holes open, and its animation:
the feature points move exactly as on the full face (the tables are carried over), the jaw
(FAP 3) opens the mouth and the lid FAPs (19, 20) close the eyes. The svg command's
--triangles brings the SVG to the size of the demo's."""

from __future__ import annotations

import argparse
import re

import numpy as np
import pytest

from facecast.animation.engine import Deformer
from facecast.cli.svg import register as add_svg_parser
from facecast.codec.face_xml import write_face
from facecast.codec.fap_text import write_fap
from facecast.errors import FacecastError
from facecast.geometry.simplify import budget, simplify_face
from facecast.model.demo_animation import demo_animation
from facecast.player.svg import animated_svg
from tests.faces import animated_default_face


@pytest.fixture(scope="module")
def full():
    return animated_default_face(10_000)[0]


@pytest.fixture(scope="module")
def small(full):
    return simplify_face(full, 1000)


def _boundary_vertices(mesh) -> set[int]:
    f = mesh.faces
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    u, c = np.unique(e, axis=0, return_counts=True)
    return set(u[c == 1].ravel().tolist())


def test_budget_and_feature_points(full, small):
    assert full.n_faces > 10_000
    assert 950 <= small.n_faces <= 1050
    assert sum(budget(full, 1000).values()) == pytest.approx(1000, abs=10)
    assert set(small.feature_points) == set(full.feature_points)
    for fp in full.feature_points:
        assert np.array_equal(small.feature_point_position(fp), full.feature_point_position(fp))
    # feature points on distinct vertices stay on distinct vertices (the lips' slit)
    def distinct(face):
        return len({(b.mesh, b.vertex) for b in face.feature_points.values()})
    assert distinct(small) == distinct(full)
    # the eye holes keep their outline: as many border vertices as before, none closed
    assert len(_boundary_vertices(small.meshes["skin"])) == len(
        _boundary_vertices(full.meshes["skin"])) > 0
    for name, mesh in small.meshes.items():
        assert mesh.n_faces <= full.meshes[name].n_faces
        assert mesh.colors is None or mesh.colors.shape == (mesh.n_vertices, 3)


def _fp_motion(face, faps: dict[int, float]) -> dict[str, np.ndarray]:
    values = np.zeros(68)
    for number, value in faps.items():
        values[number - 1] = value
    d = Deformer(face)
    moved, rest = d.deform(values), d.deform(np.zeros(68))
    offsets, start = {}, 0
    for name, mesh in face.meshes.items():
        offsets[name] = start
        start += mesh.n_vertices
    out = {}
    for fp, b in face.feature_points.items():
        i = offsets[b.mesh] + b.vertex
        out[fp] = moved[i] - rest[i]
    return out


@pytest.mark.parametrize("faps", [{3: 800}, {19: 1024, 20: 1024}, {31: 200, 32: 200}])
def test_the_animation_is_carried_over(full, small, faps):
    want, got = _fp_motion(full, faps), _fp_motion(small, faps)
    for fp in want:
        assert np.allclose(got[fp], want[fp], atol=1e-9), fp
    if 3 in faps:  # the jaw opens the mouth: the lower lip drops away from the upper
        gap = small.feature_point_position("2.3")[1] + got["2.3"][1] - (
            small.feature_point_position("2.2")[1] + got["2.2"][1])
        assert gap < -0.005
    if 19 in faps:  # the upper lids close down onto the lower ones
        for top, bottom in (("3.1", "3.3"), ("3.2", "3.4")):
            before = (small.feature_point_position(top) - small.feature_point_position(
                bottom))[1]
            after = before + got[top][1] - got[bottom][1]
            assert before > 0.005 and abs(after) < 0.3 * before, (top, after, before)


def test_bad_budget_is_refused(full):
    with pytest.raises(FacecastError, match="budget"):
        simplify_face(full, 0)
    assert simplify_face(full, 10 ** 6).n_faces == full.n_faces


def test_svg_command_triangles_reaches_the_demo_size(full, tmp_path, capsys):
    """svg --triangles 1000 on a 10k-triangle face: about 1000 triangles in the SVG (it adds
    the renderer's 24 eye socket triangles), and a size within a factor 1.6 of the demo's
    demo.svg (the built-in face at 500, drawn the same way)."""
    face_path, anim_path, out = tmp_path / "face.xml", tmp_path / "a.fap", tmp_path / "o.svg"
    write_face(full, face_path)
    anim = demo_animation()
    write_fap(anim, anim_path)
    parser = argparse.ArgumentParser(prog="facecast")
    add_svg_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["svg", str(anim_path), "--face", str(face_path), "-o", str(out),
                              "--size", "480x360", "--triangles", "1000"])
    assert args.func(args) == 0
    printed = capsys.readouterr().out
    n = int(re.search(r"(\d+) triangles \(with", printed).group(1))
    assert 950 <= n <= 1100, printed
    demo = animated_svg(animated_default_face(500)[0], anim, (480, 360), raw=False)
    ratio = out.stat().st_size / demo.optimised_bytes
    assert 1 / 1.6 < ratio < 1.6, ratio
    args = parser.parse_args(["svg", str(anim_path), "--face", str(face_path), "-o", str(out),
                              "--triangles", "0"])
    with pytest.raises(FacecastError, match="--triangles"):
        args.func(args)
