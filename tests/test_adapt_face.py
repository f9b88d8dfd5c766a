"""`facecast adapt FACE.fdp`: a face stream alone cut to the mesh level a device allows."""

from __future__ import annotations

import json

import numpy as np
import pytest

from facecast.adaptation.context import PROFILES, read_context
from facecast.cli import main
from facecast.codec.fdp import decode_fdp


@pytest.fixture(scope="module")
def face_stream(tmp_path_factory):
    from tests.didl_faces import write_streams

    folder = tmp_path_factory.mktemp("face")
    fdp, _ = write_streams(folder, triangles=4000, frames=50)
    return fdp


@pytest.fixture(scope="module")
def cut_sizes(face_stream, tmp_path_factory):
    """The bytes of each level's cut (by --level)."""
    folder = tmp_path_factory.mktemp("cuts")
    sizes = []
    for k in range(decode_fdp(face_stream.read_bytes()).n_levels):
        out = folder / f"level{k}.fdp"
        assert main(["adapt", str(face_stream), "--level", str(k), "-o", str(out), "-q"]) == 0
        sizes.append(out.stat().st_size)
    return sizes


def _expected_level(scalable, cut_sizes: list[int], profile: str, fps: float = 25.0) -> int:
    """The level the face UCD's rules pick, worked out by hand: levels whose triangles x fps
    fit the rendering budget and whose bytes arrive within the start-up delay; of those the
    smallest visible error (error x the display's shorter side, never below half a pixel),
    then the fewest bytes; with none that fits, the coarsest."""
    ctx = read_context(profile)
    face_px = min(ctx.display) if ctx.display else 2160
    ok = []
    for k in range(scalable.n_levels):
        rate_ok = scalable.n_triangles(k) * fps <= ctx.triangle_rate
        startup_ok = cut_sizes[k] * 8 / ctx.bandwidth <= ctx.startup_delay
        if rate_ok and startup_ok:
            visible = max(float(scalable.errors[k]) * face_px, 0.5)
            ok.append((visible, cut_sizes[k], k))
    return min(ok)[2] if ok else 0


@pytest.mark.parametrize("profile", PROFILES)
def test_each_profile_gets_the_level_its_limits_allow_and_it_decodes_exactly(
        face_stream, cut_sizes, tmp_path, profile, capsys):
    data = face_stream.read_bytes()
    full = decode_fdp(data)
    sizes = cut_sizes
    assert sizes == sorted(sizes) and sizes[-1] <= len(data)
    out = tmp_path / f"{profile}.fdp"
    capsys.readouterr()
    assert main(["adapt", str(face_stream), "--context", profile, "-o", str(out),
                 "--json"]) == 0
    facts = json.loads(capsys.readouterr().out)
    level = int(facts["values"]["MESH_LEVEL"])
    assert level == _expected_level(full, sizes, profile)
    assert out.stat().st_size == sizes[level]
    cut = decode_fdp(out.read_bytes())
    assert cut.n_levels == level + 1  # the levels up to the chosen one, as the gBSD cut keeps
    want, got = full.level(level), cut.level(level)
    assert got.n_faces == want.n_faces and got.n_vertices == want.n_vertices
    for name, mesh in want.meshes.items():
        np.testing.assert_array_equal(got.meshes[name].faces, mesh.faces)
        np.testing.assert_allclose(got.meshes[name].vertices, mesh.vertices, atol=1e-9)
    ctx = read_context(profile)
    if facts["feasible"]:
        assert full.n_triangles(level) * 25 <= ctx.triangle_rate


def test_the_profiles_do_not_all_get_one_level(face_stream, cut_sizes):
    """The shipped profiles differ in drawing budget and display: their levels differ too (so
    the per-profile test above sees more than one outcome)."""
    full = decode_fdp(face_stream.read_bytes())
    levels = {p: _expected_level(full, cut_sizes, p) for p in PROFILES}
    assert len(set(levels.values())) >= 2, levels


def test_phone_svg_draws_the_chapters_svg_face_at_25_fps(tmp_path):
    """The phone's budget is the chapter's 484-polygon SVG face at 25 fps: such a face fits."""
    assert read_context("phone-svg").triangle_rate == 484 * 25


def test_explain_and_overrides(face_stream, tmp_path, capsys):
    out = tmp_path / "pda.fdp"
    assert main(["adapt", str(face_stream), "--context", "pda", "-o", str(out),
                 "--explain"]) == 0
    text = capsys.readouterr().out
    assert "chosen: mesh level" in text and "animated at 25 fps" in text
    assert "triangles/s of 18,000 triangles/s" in text
    # a slower animation lets a finer level fit the same drawing budget
    assert main(["adapt", str(face_stream), "--context", "pda", "--fps", "5", "-o",
                 str(out), "--json"]) == 0
    slow = json.loads(capsys.readouterr().out)
    assert main(["adapt", str(face_stream), "--context", "pda", "--fps", "50", "-o",
                 str(out), "--json"]) == 0
    fast = json.loads(capsys.readouterr().out)
    assert slow["values"]["MESH_LEVEL"] >= fast["values"]["MESH_LEVEL"]
    assert slow["outputs"]["RENDER_RATE"] <= 18_000 or not slow["feasible"]


@pytest.mark.parametrize("args, words", [
    (["--level", "7"], "--level 7"),
    (["--context", "pda", "--fps", "half"], "--fps half"),
    (["--context", "pda", "--loa", "low"], "--loa"),
    ([], "--context"),
    (["--context", "pda", "--gbsd", "missing.gbsd.xml"], "missing.gbsd.xml"),
])
def test_bad_requests_fail_with_the_reason_and_write_nothing(face_stream, tmp_path, capsys,
                                                             args, words):
    out = tmp_path / "out.fdp"
    assert main(["adapt", str(face_stream), *args, "-o", str(out)]) == 2
    assert words in capsys.readouterr().err
    assert not out.exists()
