"""The facecast command: help, version, info, demo, and clean errors on bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import facecast
from facecast.cli import build_parser, main
from facecast.codec.fap_text import read_fap
from tests.conftest import run_here
from tests.faces import animated_default_face


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "facecast", *args], capture_output=True,
                          text=True, timeout=300)


def test_version_and_help_list_every_subcommand():
    result = run("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"facecast {facecast.__version__}"
    result = run("--help")
    assert result.returncode == 0
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) >= {"info", "demo"}
    for name in sub._name_parser_map:
        help_line = next(c.help for c in sub._choices_actions if c.dest == name)
        assert help_line, f"subcommand {name} has no one-line description"
        assert name in result.stdout and help_line in result.stdout


def test_info_on_every_real_fap_file(xface_files, capsys):
    for path in xface_files:
        assert main(["info", str(path)]) == 0
        out = capsys.readouterr().out
        seq = read_fap(path)
        assert f"frames:    {seq.n_frames}" in out
        assert "fps:       25" in out and "version:   2.1" in out
        assert f"active FAPs: {len(seq.active_faps())} of 68" in out
        assert "group  2" in out and "open_jaw" in out


def test_info_reports_header_mismatch(tmp_path, capsys):
    path = tmp_path / "short.fap"
    path.write_text("2.1 n 25 9\n" + " ".join(["0", "0", "1"] + ["0"] * 65) + "\n0 5\n")
    assert main(["info", str(path)]) == 0
    assert "announces 9 frames but the file holds 1" in capsys.readouterr().out


@pytest.mark.parametrize("content", ["2.1 n 25 1\n1 1\n0\n", "garbage", "2.1 n 25 1\n" +
                                     " ".join(["0", "0"] + ["1"] * 66) + "\n0 1 2\n"])
def test_malformed_file_one_line_exit_2(tmp_path, content):
    path = tmp_path / "bad.fap"
    path.write_text(content)
    result = run("info", str(path))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"facecast: error: {path}:")
    assert "Traceback" not in result.stderr


def test_missing_file_and_bad_arguments():
    result = run("info", "/no/such/file.fap")
    assert result.returncode == 2 and "no such file" in result.stderr
    result = run("demo", "--triangles", "lots")
    assert result.returncode == 2 and "invalid int value" in result.stderr
    result = run("no-such-command")
    assert result.returncode == 2


def test_demo_writes_the_face_and_the_animation(demo_run, tmp_path):
    out, result = demo_run
    assert result.returncode == 0, result.stderr
    assert (out / "face.xml").is_file() and (out / "demo.fap").is_file()
    for name in ("demo", "demo-scalable"):
        assert (out / f"{name}.fba").is_file() and (out / f"{name}.gbsd.xml").is_file()
        decoded = run("decode", str(out / f"{name}.fba"), "-o",
                      str(tmp_path / f"{name}.back.fap"))
        assert decoded.returncode == 0, decoded.stderr
    assert str(out / "face.xml") in result.stdout and str(out / "demo.fap") in result.stdout
    anim = read_fap(out / "demo.fap")
    assert anim.n_frames == 125 and anim.fps == 25
    info = run("info", str(out / "face.xml"))
    assert info.returncode == 0, info.stderr
    assert "feature points: 84 of 84" in info.stdout
    for mesh in ("skin", "left_eye", "right_eye", "upper_teeth", "lower_teeth", "tongue"):
        assert mesh in info.stdout
    # the adapted streams, one per profile, and the table
    from facecast.adaptation.context import PROFILES
    from facecast.codec.fba.scalable import decode_scalable

    for profile in PROFILES:
        adapted = decode_scalable((out / f"demo-{profile}.fba").read_bytes())
        assert adapted.n_frames in (125, 63) and profile in result.stdout
    assert "kbit/s" in result.stdout.split("profile", 1)[1]
    # the players' outputs: videos that read back, SVGs that parse, the page that links them
    import cv2
    from lxml import etree

    for name in ("demo.mp4", "demo-2d.mp4", "demo.webm", "demo-2d.webm"):
        capture = cv2.VideoCapture(str(out / name))
        count = 0
        while capture.read()[0]:
            count += 1
        capture.release()
        assert count == 125, name
    for name in ("demo.svg", "demo-gouraud.svg"):
        assert etree.parse(str(out / name)).getroot().tag.endswith("svg")
    page = (out / "index.html").read_text()
    for name in ("demo.webm", "demo-2d.webm", "demo.svg", "demo-gouraud.svg", "demo.mp4"):
        assert f'"{name}"' in page and (out / name).is_file()


def test_decode_and_info_on_the_shared_bitstreams(tmp_path):
    from tests.conftest import shared_path

    folder = shared_path("data", "fba")
    stream = folder / "anger-q1.fba"
    out = tmp_path / "anger.fap"
    result = run("decode", str(stream), "-o", str(out))
    assert result.returncode == 0, result.stderr
    assert read_fap(out).values.tolist() == read_fap(folder / "anger-q1.expected.fap"
                                                     ).values.tolist()
    info = run("info", str(stream))
    assert info.returncode == 0 and "frames:    108" in info.stdout and "kbit/s" in info.stdout
    cut = tmp_path / "cut.fba"
    cut.write_bytes(stream.read_bytes()[:200])
    bad = run("decode", str(cut), "-o", str(tmp_path / "cut.fap"))
    assert bad.returncode == 2 and "byte" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "cut.fap").exists()


def test_encode_plain_and_scalable_with_gbsd(tmp_path, xface_files, capsys):
    source = next(p for p in xface_files if p.name == "joy.fap")
    for extra in ([], ["--scalable", "--segment-frames", "54"]):
        out, desc = tmp_path / "joy.fba", tmp_path / "joy.gbsd.xml"
        result = run_here(capsys, "encode", str(source), "-o", str(out), "--gbsd", str(desc),
                          *extra)
        assert result.returncode == 0, result.stderr
        assert "kbit/s" in result.stdout and desc.read_bytes().startswith(b"<?xml")
        described = run_here(capsys, "info", str(desc))
        assert described.returncode == 0 and "MPEG-21 DIA gBSD" in described.stdout
        back = tmp_path / "back.fap"
        assert run_here(capsys, "decode", str(out), "-o", str(back)).returncode == 0
        original, decoded = read_fap(source), read_fap(back)
        assert decoded.n_frames == original.n_frames
        assert (decoded.mask == original.mask).all()
        assert abs(decoded.values - original.values).max() <= 85  # half the largest step
    from facecast.codec.fba.dct import max_error

    out, back = tmp_path / "joy-dct.fba", tmp_path / "joy-dct.fap"
    result = run_here(capsys, "encode", str(source), "-o", str(out), "--coding", "dct",
                      "--quant", "2")
    assert result.returncode == 0, result.stderr
    assert run_here(capsys, "decode", str(out), "-o", str(back)).returncode == 0
    original, decoded = read_fap(source), read_fap(back)
    assert decoded.n_frames == original.n_frames and (decoded.mask == original.mask).all()
    err = abs(decoded.values - original.values).max(axis=0, where=original.mask, initial=0)
    assert (err <= max_error(2)).all()
    scal = tmp_path / "joy-dct-scalable.fba"
    result = run_here(capsys, "encode", str(source), "-o", str(scal), "--coding", "dct",
                      "--scalable", "--quant", "2", "--gbsd",
                      str(tmp_path / "joy-dct-scalable.gbsd.xml"))
    assert result.returncode == 0, result.stderr
    assert "DCT" in run_here(capsys, "info", str(scal)).stdout
    assert run_here(capsys, "decode", str(scal), "-o", str(back)).returncode == 0
    decoded = read_fap(back)
    assert (decoded.mask == original.mask).all()
    err = abs(decoded.values - original.values).max(axis=0, where=original.mask, initial=0)
    assert (err <= max_error(2)).all()
    for bad, message in ((["--quant", "40"], "1..31"), (["--quant", "0"], "1..31")):
        result = run_here(capsys, "encode", str(source), "-o", str(tmp_path / "x.fba"), *bad)
        assert result.returncode == 2 and message in result.stderr
        assert not (tmp_path / "x.fba").exists()


def test_a_reader_that_stops_reading_ends_the_command_quietly(tmp_path):
    """`facecast info long.fap | head`: the reader goes away; no "Broken pipe" error."""
    from facecast.codec.fap_text import write_fap
    from tests.conftest import all_faps_sequence

    path = tmp_path / "long.fap"
    write_fap(all_faps_sequence(400), path)
    with subprocess.Popen([sys.executable, "-m", "facecast", "info", str(path)],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE) as proc:
        proc.stdout.close()  # the reader of a real pipe stops before the first line
        err = proc.stderr.read().decode()
        code = proc.wait(timeout=300)
    assert code == 141 and without_compile_note(err) == "", err
    shell = subprocess.run(f"{sys.executable} -m facecast info {path} | head -n 2",
                           shell=True, capture_output=True, text=True, timeout=300)
    assert shell.returncode == 0 and without_compile_note(shell.stderr) == "", shell.stderr
    assert shell.stdout.splitlines() == [f"file:      {path}", "kind:      ASCII FAP file"]


def test_adapt_by_overrides_alone_needs_no_context(tmp_path, capsys):
    from facecast.codec.fap_text import write_fap
    from facecast.codec.fba.scalable import decode_scalable
    from facecast.mpeg4.loa import loa_mask
    from tests.conftest import all_faps_sequence

    source, stream, gbsd = tmp_path / "in.fap", tmp_path / "in.fba", tmp_path / "in.gbsd.xml"
    write_fap(all_faps_sequence(200), source)
    assert main(["encode", str(source), "-o", str(stream), "--scalable", "--gbsd",
                 str(gbsd)]) == 0
    base = ["adapt", str(stream), "--gbsd", str(gbsd)]
    for override in (["--loa", "low"], ["--fps", "12.5"]):
        out, pc = tmp_path / "out.fba", tmp_path / "pc.fba"
        capsys.readouterr()
        assert main(base + override + ["-o", str(out)]) == 0
        assert "unconstrained" in capsys.readouterr().out
        # nothing in pc's context binds: the same choice, byte for byte
        assert main(base + override + ["--context", "pc", "-o", str(pc)]) == 0
        assert out.read_bytes() == pc.read_bytes()
        got = decode_scalable(out.read_bytes())
        if override[0] == "--loa":
            assert got.fps == 25 and got.n_frames == 200
            assert not (got.mask & ~loa_mask("low")).any()
        else:
            assert got.fps == 12.5 and got.n_frames == 100
            assert got.active_faps().tolist() == decode_scalable(stream.read_bytes()
                                                                 ).active_faps().tolist()
    # neither a context nor an override: one line, exit 2, nothing written
    never = tmp_path / "never.fba"
    result = run(*base, "-o", str(never))
    assert result.returncode == 2 and "--context" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not never.exists()
    # the engine's override errors come out in the command's words
    capsys.readouterr()
    assert main(base + ["--fps", "7", "-o", str(never)]) == 2
    assert "--fps 7: this stream can be sent at 25 or 12.5" in capsys.readouterr().err
    assert main(base + ["--loa", "head=low", "-o", str(never)]) == 2
    assert "--loa: the head region is always sent" in capsys.readouterr().err
    assert not never.exists()


def test_library_errors_are_worded_by_the_command(tmp_path, capsys, monkeypatch, demo_run):
    """Library errors name no flag; the command that passed the value names its own."""
    from facecast.codec.fap_text import write_fap
    from facecast.model.fap_sequence import FapSequence

    anim, stream, gbsd = tmp_path / "a.fap", tmp_path / "a.fba", tmp_path / "a.gbsd.xml"
    write_fap(FapSequence.zeros(30, fps=25, active=(3, 19)), anim)
    assert main(["encode", str(anim), "-o", str(stream), "--gbsd", str(gbsd)]) == 0
    capsys.readouterr()
    never = tmp_path / "never.fba"
    assert main(["adapt", str(stream), "--gbsd", str(gbsd), "--loa", "low", "-o",
                 str(never)]) == 2
    err = capsys.readouterr().err
    assert "plain FAP stream" in err and "(facecast encode --scalable)" in err
    assert not never.exists()
    # a window player's frame rate: the library's "fps" is play's --fps
    import facecast.player.window as window

    monkeypatch.setattr(window, "display_available", lambda: True)
    face = demo_run[0] / "face.xml"
    capsys.readouterr()
    assert main(["play", str(anim), "--face", str(face), "--fps", "1e9"]) == 2
    assert "facecast: error: --fps 1e+09: play at 0.01 to 1000" in capsys.readouterr().err


# ---------------------------------------------------------------------- issue 11: what commands say
def _skin_and_points(folder, drop=(), extra=""):
    """The default face's skin as OBJ and a feature point file of its skin points, less
    ``drop``, plus ``extra`` lines."""
    from facecast.codec.mesh_files import save_meshes
    from facecast.model.default_face import default_face

    face = default_face(triangles=1000)
    skin, points = folder / "skin.obj", folder / "min.fp"
    save_meshes([face.meshes["skin"]], skin)
    lines = [f"{fp} {b.vertex}" for fp, b in face.feature_points.items()
             if b.mesh == "skin" and fp not in drop]
    points.write_text("\n".join(lines) + "\n" + extra)
    return face, skin, points


def test_fat_names_every_point_the_fapu_lack_in_one_line(tmp_path, capsys):
    # the skin alone lacks the pupils (3.5, 3.6, on the eyeballs); drop a lid of each eye
    # (IRISD is measured on either eye) and a lip corner
    _, skin, points = _skin_and_points(tmp_path, drop=("3.1", "3.4", "8.4"))
    out = tmp_path / "face.xml"
    assert main(["fat", str(skin), "--points", str(points), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and not out.exists()
    assert err[0].startswith(f"facecast: error: {points}: the FAPU need feature points")
    assert "<input>" not in err[0]
    for needed in ("IRISD: 3.1 (or 3.4);", "ES: 3.5 and 3.6;", "ENS: 3.5 and 3.6;", "MW: 8.4 "):
        assert needed in err[0]


def test_fat_warns_of_a_mouth_with_no_slit_and_still_builds(tmp_path, capsys):
    face, skin, points = _skin_and_points(tmp_path, drop=("2.3",))
    upper_lip = face.feature_points["2.2"].vertex
    used = {b.vertex for b in face.feature_points.values() if b.mesh == "skin"}
    free = [v for v in range(face.meshes["skin"].n_vertices) if v not in used]
    with points.open("a") as f:  # pupils somewhere on the skin, and the lower lip on the upper
        f.write(f"3.5 {free[0]}\n3.6 {free[1]}\n2.3 {upper_lip}\n")
    out = tmp_path / "face.xml"
    assert main(["fat", str(skin), "--points", str(points), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    n = len(points.read_text().splitlines())
    warning = [line for line in err.splitlines() if line.startswith("facecast: warning:")]
    assert warning == [f"facecast: warning: {points}:{n}: feature points 2.2 (line "
                       f"{list(face.feature_points).index('2.2') + 1}) and 2.3 share vertex "
                       f"{upper_lip} of mesh 'skin': a mouth with no slit: the lips cannot part"]
    assert out.is_file()
    # the points not bound are listed once, beside the FAPs they leave without a table
    assert "feature points; not bound: " in err and "6.1" in err


def test_an_error_raised_below_a_reader_is_placed_in_the_file_read(tmp_path):
    from facecast.codec.formats import FileFormat, FormatRegistry
    from facecast.errors import FaceDefinitionError

    def load(path):  # as a model check deep under a reader: it knows no file
        raise FaceDefinitionError("the face binds no feature point", line=3)

    registry = FormatRegistry([FileFormat("thing", "thing file", (".thing",),
                                          lambda head: head.startswith(b"THING"), load)])
    path = tmp_path / "a.thing"
    path.write_bytes(b"THING\n")
    with pytest.raises(FaceDefinitionError) as info:
        registry.load(path, "thing")
    assert str(info.value) == f"{path}:3: the face binds no feature point"


def test_adapt_takes_fps_full_and_half_as_its_help_offers(tmp_path, capsys):
    from facecast.codec.fap_text import write_fap
    from facecast.codec.fba.scalable import decode_scalable
    from tests.conftest import all_faps_sequence

    source, stream, gbsd = tmp_path / "in.fap", tmp_path / "in.fba", tmp_path / "in.gbsd.xml"
    write_fap(all_faps_sequence(100), source)
    assert main(["encode", str(source), "-o", str(stream), "--scalable", "--gbsd",
                 str(gbsd)]) == 0
    base = ["adapt", str(stream), "--gbsd", str(gbsd)]
    with pytest.raises(SystemExit):
        main(["adapt", "--help"])
    assert "full or half" in capsys.readouterr().out
    half, number, full = (tmp_path / f"{n}.fba" for n in ("half", "number", "full"))
    assert main(base + ["--fps", "half", "-o", str(half)]) == 0
    assert main(base + ["--fps", "12.5", "-o", str(number)]) == 0
    assert main(base + ["--context", "pc", "--fps", "full", "-o", str(full)]) == 0
    assert half.read_bytes() == number.read_bytes()
    assert decode_scalable(half.read_bytes()).fps == 12.5
    assert decode_scalable(full.read_bytes()).fps == 25
    capsys.readouterr()
    never = tmp_path / "never.fba"
    assert main(base + ["--fps", "quarter", "-o", str(never)]) == 2
    assert capsys.readouterr().err.strip() == ("facecast: error: --fps quarter: expected full "
                                               "or half, or a frame rate above 0 such as 12.5")
    # an unknown profile is the --context given, not a file placeholder
    assert main(base + ["--context", "phne", "-o", str(never)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("facecast: error: --context phne: unknown device profile (did you "
                          "mean 'phone-svg'?)") and "<input>" not in err
    assert not never.exists()


def test_the_demo_decision_table_shows_the_regions_the_animation_moves(demo_run):
    from facecast.mpeg4.loa import ADAPTABLE, REGIONS, region_faps

    out, result = demo_run
    lines = result.stdout.splitlines()
    anim = read_fap(out / "demo.fap")
    moved = [REGIONS[r] for r in ADAPTABLE if anim.mask[:, region_faps(r)].any()]
    empty = [REGIONS[r] for r in ADAPTABLE if REGIONS[r] not in moved]
    assert empty, "the demo animation moves every region: this test shows nothing"
    header = next(line.split() for line in lines if line.strip().startswith("profile "))
    assert header == ["profile", *moved, "fps", "bytes", "kbit/s"]
    intro = next(line for line in lines if "for each device profile" in line)
    assert intro.endswith(f"no FAP of the animation is in the {' or '.join(empty)} "
                          f"region{'s' if len(empty) > 1 else ''}:")


def test_pose_says_which_frame_and_suggests_fap_names(tmp_path, capsys):
    from facecast.codec.face_xml import write_face
    from facecast.codec.fap_text import write_fap
    from facecast.model.fap_sequence import FapSequence

    face, _ = animated_default_face(1000)
    face_path, anim, out = tmp_path / "face.xml", tmp_path / "a.fap", tmp_path / "p.obj"
    write_face(face, face_path)
    write_fap(FapSequence.zeros(7, fps=25, active=[3]), anim)
    assert main(["pose", str(face_path), str(anim), "-o", str(out)]) == 0
    assert f"wrote {out}  (frame 0 of 7 (no --frame given); FAPs 3)" in capsys.readouterr().out
    assert main(["pose", str(face_path), str(anim), "--frame", "-1", "-o", str(out)]) == 0
    assert "(frame 6 of 7; FAPs 3)" in capsys.readouterr().out
    never = tmp_path / "never.obj"
    assert main(["pose", str(face_path), "--fap", "open_jw=3", "-o", str(never)]) == 2
    assert capsys.readouterr().err.strip() == ("facecast: error: --fap 'open_jw=3': unknown FAP "
                                               "name 'open_jw' (did you mean 'open_jaw'?)")
    assert main(["pose", str(face_path), "--fap", "zzz=3", "-o", str(never)]) == 2
    assert "did you mean" not in capsys.readouterr().err
    assert not never.exists()


def test_render_2d_refuses_a_view_it_cannot_show(tmp_path, capsys):
    from facecast.codec.fap_text import write_fap
    from facecast.model.fap_sequence import FapSequence

    anim, out = tmp_path / "a.fap", tmp_path / "r.mp4"
    write_fap(FapSequence.zeros(3, fps=25, active=[3]), anim)
    for view in ("three-quarter", "three-quarter-right"):
        assert main(["render", str(anim), "--face", str(tmp_path / "face-2d.xml"), "--mode",
                     "2d", "--view", view, "-o", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"facecast: error: --view {view}: --mode 2d warps a frontal "
                              "portrait") and len(err.splitlines()) == 1
    assert not out.exists()



# ------------------------------------------------------------------ issue 11: output for scripts
def without_compile_note(text: str) -> str:
    """Standard error less the note a first run on a cold numba cache adds."""
    from facecast.cli.compiling import NOTE

    return "".join(line for line in text.splitlines(keepends=True)
                   if line.strip() != f"note: {NOTE}")


def test_dash_is_standard_input_and_output_through_real_pipes(tmp_path, xface_files):
    """`cat x.fap | encode - -o - | decode - -o - | info -`: real pipes; the bytes on each
    pipe are those the command writes to a file, the progress lines go to standard error."""
    import os

    source = next(p for p in xface_files if p.name == "joy.fap")
    stream, back = tmp_path / "joy.fba", tmp_path / "joy.fap"
    assert run("encode", str(source), "-o", str(stream)).returncode == 0
    assert run("decode", str(stream), "-o", str(back)).returncode == 0
    cmd = [sys.executable, "-m", "facecast"]
    with open(source, "rb") as feed:
        enc = subprocess.Popen(cmd + ["encode", "-", "-o", "-"], stdin=feed,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    dec = subprocess.Popen(cmd + ["decode", "-", "-o", "-"], stdin=enc.stdout,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    enc.stdout.close()
    decoded, dec_err = dec.communicate(timeout=300)
    enc_err = enc.stderr.read().decode()
    assert enc.wait(timeout=300) == 0 and dec.returncode == 0, (enc_err, dec_err)
    # the same frames; the header names the source (standard input, not the file's stem)
    head, body = decoded.split(b"\n", 1)
    assert body == back.read_bytes().split(b"\n", 1)[1]
    assert head.split()[-2:] == back.read_bytes().split(b"\n", 1)[0].split()[-2:]
    # (a first run on a cold numba cache also says "note: compiling (first run only)")
    enc_err, dec_err = (without_compile_note(e) for e in (enc_err, dec_err.decode()))
    assert enc_err.startswith("wrote standard output  (") and "kbit/s" in enc_err
    assert dec_err.startswith("wrote standard output  (")
    assert not (tmp_path / "-").exists(), "no file named -"
    # decode x.fba -o -, and encode - -o - alone: the same bytes as the files
    result = subprocess.run(cmd + ["decode", str(stream), "-o", "-"], capture_output=True,
                            timeout=300)
    assert result.returncode == 0 and result.stdout == back.read_bytes()
    result = subprocess.run(cmd + ["encode", "-", "-o", "-"], input=source.read_bytes(),
                            capture_output=True, timeout=300)
    assert result.returncode == 0 and result.stdout == stream.read_bytes()
    # cat x.fap | facecast info -
    shell = subprocess.run(f"cat {source} | {sys.executable} -m facecast info -", shell=True,
                           capture_output=True, text=True, timeout=300, env=os.environ)
    assert shell.returncode == 0, shell.stderr
    assert shell.stdout.splitlines()[:2] == ["file:      standard input",
                                             "kind:      ASCII FAP file"]
    assert f"frames:    {read_fap(source).n_frames}" in shell.stdout


def test_quiet_prints_nothing_but_errors(tmp_path, xface_files):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("encode", "decode", "adapt", "fat", "pose", "render", "face2d", "svg", "demo",
                 "fetch"):
        options = {o for a in sub.choices[name]._actions for o in a.option_strings}
        assert {"-q", "--quiet"} <= options, name
    source = next(p for p in xface_files if p.name == "joy.fap")
    stream, back = tmp_path / "joy.fba", tmp_path / "joy.fap"
    loud = run("encode", str(source), "-o", str(stream))
    assert loud.stdout.startswith(f"wrote {stream}")
    for args in (["encode", str(source), "-o", str(stream), "--gbsd",
                  str(tmp_path / "joy.gbsd.xml"), "--quiet"],
                 ["decode", str(stream), "-o", str(back), "-q"]):
        result = run(*args)
        assert result.returncode == 0 and result.stdout == "" and result.stderr == "", args
    assert read_fap(back).n_frames == read_fap(source).n_frames
    # errors still say what went wrong
    result = run("encode", str(source), "-o", str(tmp_path / "x.fba"), "--quant", "40", "-q")
    assert result.returncode == 2 and "1..31" in result.stderr and result.stdout == ""


def test_profiles_lists_the_shipped_device_profiles():
    import json
    import math

    from facecast.adaptation.context import PROCESSING_BUDGETS, PROFILES, read_context

    result = run("profiles")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].split()[:3] == ["profile", "display", "renders"]
    rows = {line.split()[0]: line for line in lines[1:len(PROFILES) + 1]}
    assert list(rows) == list(PROFILES)
    objects = [json.loads(line) for line in run("profiles", "--json").stdout.splitlines()]
    assert [o["profile"] for o in objects] == list(PROFILES)
    for facts in objects:
        ctx = read_context(facts["profile"])
        budget = PROCESSING_BUDGETS[facts["processing_class"]]
        assert facts["processing_budget"] == (None if math.isinf(budget) else budget)
        assert facts["bandwidth"] == ctx.bandwidth and facts["display"] == list(ctx.display)
        assert sorted(facts["rendering"]) == sorted(ctx.rendering)
        row = rows[facts["profile"]]
        assert f"{facts['display'][0]}x{facts['display'][1]}" in row
        assert f"class {facts['processing_class']}" in row and f"{ctx.bandwidth:,.0f}" in row
        # the drawing budget as the UED file writes it (facecast:FaceRenderingType/@triangleRate)
        from importlib import resources

        from lxml import etree
        ued = etree.fromstring(resources.files("facecast.schemas").joinpath(
            "ued", f"{facts['profile']}.xml").read_bytes())
        written = ued.xpath("//@triangleRate")
        assert written, facts["profile"]
        assert f"{float(written[0]):,.0f} triangles/s" in row


def test_adapt_explain_json_is_the_decision(tmp_path):
    import json

    from facecast.codec.fap_text import write_fap
    from facecast.codec.fba.scalable import decode_scalable
    from tests.conftest import all_faps_sequence

    source, stream, gbsd = tmp_path / "in.fap", tmp_path / "in.fba", tmp_path / "in.gbsd.xml"
    write_fap(all_faps_sequence(200), source)
    assert run("encode", str(source), "-o", str(stream), "--scalable", "--gbsd",
               str(gbsd)).returncode == 0
    out = tmp_path / "pda.fba"
    result = run("adapt", str(stream), "--gbsd", str(gbsd), "--context", "pda", "-o", str(out),
                 "--explain", "--json")
    assert result.returncode == 0, result.stderr
    facts = json.loads(result.stdout)  # standard output holds the one object, nothing else
    assert facts["context"] == "pda" and facts["bytes"] == out.stat().st_size
    assert facts["input_bytes"] == stream.stat().st_size
    assert facts["explanation"] and "candidates" in facts["explanation"][0]
    assert facts["outputs"]["COST"] <= 700  # pda: processing class 2, 700 FAP values/s
    got = decode_scalable(out.read_bytes())
    assert facts["chosen"]["fps"] == f"{got.fps:g}"
    assert result.stderr.startswith(f"wrote {out}")
    text = run("adapt", str(stream), "--gbsd", str(gbsd), "--context", "pda", "-o", str(out),
               "--explain")
    assert text.stdout.splitlines()[:len(facts["explanation"])] == facts["explanation"]


def test_options_a_review_found_unchecked_are_one_line_errors(tmp_path, capsys):
    """--segment-frames below 1 for a plain gBSD, --intra with --scalable, an animation with
    no frame, '-' for outputs only files can take, the demo's --triangles: one line, exit 2,
    nothing written; a frame rate the plain layout cannot hold is a warning."""
    from facecast.codec.fap_text import write_fap
    from facecast.model.fap_sequence import FapSequence

    anim = tmp_path / "a.fap"
    write_fap(FapSequence.zeros(30, fps=25, active=(3,)), anim)
    empty = tmp_path / "empty.fap"
    empty.write_text("2.1 empty 25 0\n")
    out = tmp_path / "never.fba"
    for args, words in (
            (["encode", str(anim), "-o", str(out), "--gbsd", str(tmp_path / "g.gbsd.xml"),
              "--segment-frames", "0"], "--segment-frames 0: a gBSD unit holds at least 1"),
            (["encode", str(anim), "-o", str(out), "--scalable", "--intra", "5"],
             "--intra 5: the scalable layout"),
            (["encode", str(empty), "-o", str(out)], "the animation has no frame to encode"),
            (["demo", "--out", str(tmp_path / "d"), "--triangles", "1"],
             "--triangles 1: the default face is made with 500 to"),
    ):
        result = run_here(capsys, *args)
        assert result.returncode == 2, (args, result.stderr)
        lines = [x for x in result.stderr.splitlines() if not x.startswith("facecast: warning")]
        assert len(lines) == 1 and words in lines[0], (args, result.stderr)
        assert not out.exists() and not (tmp_path / "d").exists()
    stream, gbsd = tmp_path / "s.fba", tmp_path / "s.gbsd.xml"
    assert run_here(capsys, "encode", str(anim), "-o", str(stream), "--scalable", "--gbsd",
                    str(gbsd)).returncode == 0
    result = run_here(capsys, "adapt", str(stream), "--gbsd", str(gbsd), "--loa", "low", "-o", "-")
    assert result.returncode == 2 and "-o -: this command writes files only" in result.stderr
    assert not (Path.cwd() / "-").exists()
    fast = tmp_path / "fast.fap"
    write_fap(FapSequence.zeros(3, fps=300, active=(3,)), fast)
    result = run_here(capsys, "encode", str(fast), "-o", str(tmp_path / "fast.fba"))
    assert result.returncode == 0 and "300 is written as 255.938" in result.stderr
