"""facecast batch: a generated catalogue on Dask with 1 and 2 local worker processes and on a
cluster the test starts itself; a corrupt file and a file gone after the scan fail their own
tasks only; a killed batch resumes without redoing what it made; a rerun with nothing changed
does no work."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed", reason="facecast[batch] (dask distributed) not installed")

from facecast.batch.catalogue import scan  # noqa: E402
from facecast.batch.manifest import COLUMNS, file_sha256  # noqa: E402
from facecast.batch.plan import Options, build_plan  # noqa: E402
from facecast.batch.runner import run_batch  # noqa: E402
from facecast.cli import main  # noqa: E402

PROFILES = ("pc", "phone-svg")
CORRUPT = "bad.fap"
GONE = "clips/gone.fap"


def write_catalogue(folder: Path, clips: int, frames: int = 30, corrupt: bool = True) -> Path:
    """Short .fap clips (and one as an .fba stream), and a corrupt .fap."""
    from facecast.codec.fap_text import write_fap
    from facecast.codec.fba import encode_fba
    from tests.conftest import all_faps_sequence

    (folder / "clips").mkdir(parents=True)
    for k in range(clips):
        write_fap(all_faps_sequence(frames, seed=k), folder / "clips" / f"clip{k}.fap")
    (folder / "talk.fba").write_bytes(encode_fba(all_faps_sequence(frames, seed=99)))
    if corrupt:
        (folder / CORRUPT).write_text("2.1 broken 25\nthis is no FAP data\n")
    return folder


def outputs(out: Path) -> dict[str, bytes]:
    """Every output file of a batch (the manifest aside), by its path in the folder."""
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and not p.name.startswith("manifest.")}


def manifest_rows(out: Path, drop=("seconds",)) -> list[dict]:
    """The CSV manifest's rows without the columns in ``drop``."""
    with open(out / "manifest.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    return [{k: v for k, v in row.items() if k not in drop} for row in rows]


def jsonl_rows(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    """A Dask scheduler and two one-thread workers on loopback, as subprocesses."""
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads",
                 "1", "--no-dashboard", "--host", "127.0.0.1"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


@pytest.fixture(scope="module")
def runs(tmp_path_factory, cluster):
    """One plan (scanned with clips/gone.fap, deleted before the run) run with 1 local
    worker, 2 local worker processes and on the test's cluster."""
    root = write_catalogue(tmp_path_factory.mktemp("catalogue"), clips=2)
    (root / GONE).write_bytes((root / "clips" / "clip0.fap").read_bytes())
    tasks = build_plan(scan(root), Options(profiles=PROFILES))
    (root / GONE).unlink()  # gone after the scan
    base = tmp_path_factory.mktemp("out")
    done = {}
    for name, kwargs in (("one", {"workers": 1}), ("two", {"workers": 2}),
                         ("cluster", {"scheduler": cluster})):
        done[name] = (base / name, run_batch(tasks, base / name, **kwargs))
    return root, tasks, done


def test_same_outputs_and_manifests_with_1_2_workers_and_a_cluster(runs):
    _, tasks, done = runs
    (one, s1), (two, s2), (clu, s3) = done["one"], done["two"], done["cluster"]
    files = outputs(one)
    # 3 good animations: plain (2 files), scalable (3), 2 profiles x 2 files each
    assert len(files) == 3 * (2 + 3 + 2 * 2)
    assert outputs(two) == files and outputs(clu) == files
    assert manifest_rows(two) == manifest_rows(one) == manifest_rows(clu)
    for summary in (s1, s2, s3):
        assert (summary.ok, summary.failed, summary.skipped) == (12, 8, 0)
        assert summary.exit_status == 1


def test_manifest_lists_each_output_with_its_size_hash_and_decision(runs):
    root, tasks, done = runs
    out = done["one"][0]
    rows = manifest_rows(out, drop=())
    assert [r["task"] for r in rows] == [t.key for t in tasks for _ in t.outputs]
    assert list(rows[0]) == list(COLUMNS)
    for row in (r for r in rows if r["status"] == "ok"):
        assert int(row["bytes"]) == (out / row["output"]).stat().st_size
        assert row["input_sha256"] == file_sha256(root / row["input"])
        assert row["options"] == ("segment_frames=500" if row["step"] != "package" else "")
        assert float(row["seconds"]) > 0
        if row["step"] == "adapt":
            decision = json.loads(row["decision"])
            assert decision["feasible"] is True
            # the phone (processing class 1, 300 FAP values/s) cannot take 68 FAPs at 25 fps
            assert (decision["fps"] == "25") == (row["profile"] == "pc")
    # the JSONL holds the same rows, appended as the tasks ended
    assert sorted((r["task"], r["output"]) for r in jsonl_rows(out)) == \
        sorted((r["task"], r["output"]) for r in rows)


def test_adapted_streams_decode_to_the_chosen_rate(runs):
    from facecast.codec.fba.codings import decode_fba

    out = runs[2]["one"][0]
    full = decode_fba((out / "clips/clip0/clip0.fba").read_bytes())
    phone = decode_fba((out / "clips/clip0/phone-svg/clip0.fba").read_bytes())
    pc = decode_fba((out / "clips/clip0/pc/clip0.fba").read_bytes())
    assert pc.n_frames == full.n_frames == 30
    assert phone.fps == pytest.approx(full.fps / 2)
    plain = decode_fba((out / "clips/clip0/clip0.plain.fba").read_bytes())
    assert plain.n_frames == 30


def test_a_corrupt_file_fails_its_own_tasks_only_with_one_line(runs):
    _, _, done = runs
    rows = manifest_rows(done["one"][0], drop=())
    failed = [r for r in rows if r["status"] == "failed"]
    assert {r["input"] for r in failed} == {CORRUPT, GONE}
    assert all(r["status"] == "ok" for r in rows if r["input"] not in (CORRUPT, GONE))
    for row in failed:
        assert "\n" not in row["error"] and row["bytes"] == ""
        if row["input"] == CORRUPT and row["step"].startswith("encode"):
            assert row["error"].startswith(f"{CORRUPT}:1: ")  # the file and the line
        elif row["step"] == "adapt":  # its dependants: not made, and why
            assert row["error"].startswith("not made: encode-scalable ")
    assert not (done["one"][0] / "bad").exists()


def test_a_file_gone_after_the_scan_fails_its_tasks_only(runs):
    _, _, done = runs
    rows = [r for r in manifest_rows(done["two"][0], drop=()) if r["input"] == GONE]
    assert len(rows) == 2 + 3 + 2 * 2
    encodes = [r for r in rows if r["step"].startswith("encode")]
    assert all(r["error"] == f"{GONE}: cannot read: No such file or directory"
               for r in encodes)


def batch_argv(root: Path, out: Path, *more: str) -> list[str]:
    return ["batch", str(root), "-o", str(out), "--profiles", ",".join(PROFILES), *more]


def test_a_killed_batch_resumes_without_redoing_finished_outputs(tmp_path):
    root = write_catalogue(tmp_path / "catalogue", clips=4, frames=24, corrupt=False)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "facecast", *batch_argv(root, out, "-q")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "manifest.jsonl").is_file() and \
                    len((out / "manifest.jsonl").read_bytes().splitlines()) >= 4:
                break
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err.decode()
    first = manifest_rows(out, drop=())  # a consistent manifest: the finished tasks
    made = {r["output"] for r in first if r["status"] == "ok"}
    total = 5 * (2 + 3 + 2 * 2)
    assert 4 <= len(made) < total and all(r["status"] == "ok" for r in first)
    before = {o: ((out / o).stat().st_ino, (out / o).stat().st_mtime_ns) for o in made}
    assert main(batch_argv(root, out, "-q")) == 0
    rows = manifest_rows(out, drop=())
    assert len(rows) == total and {r["status"] for r in rows} <= {"ok", "skipped"}
    for row in rows:
        assert (row["status"] == "skipped") == (row["output"] in made), row
        assert (out / row["output"]).stat().st_size == int(row["bytes"])
    assert {o: ((out / o).stat().st_ino, (out / o).stat().st_mtime_ns) for o in made} == before
    assert not [p for p in out.rglob(".*.tmp")]
    # a rerun with nothing changed does no work: every task skipped, no file written
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()
              and not p.name.startswith("manifest.")}
    assert main(batch_argv(root, out, "-q")) == 0
    assert {r["status"] for r in manifest_rows(out)} == {"skipped"}
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps


def test_bad_arguments_exit_2(tmp_path, capsys):
    root = write_catalogue(tmp_path / "catalogue", clips=0, corrupt=False)
    assert main(batch_argv(root, root / "out")) == 2
    assert "inside the catalogue" in capsys.readouterr().err
    assert main(["batch", str(root), "-o", str(tmp_path / "o"), "--profiles", "pc,fridge"]) \
        == 2
    assert "--profiles pc,fridge: fridge is no profile" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "none"), "-o", str(tmp_path / "o")]) == 2
    assert main(["batch", str(root), "-o", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert main(["batch", str(root), "-o", str(tmp_path / "o"), "--segment-frames", "7"]) == 2
    assert "--segment-frames 7: " in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_an_animation_with_its_face_is_packaged_and_adapted_jointly(tmp_path):
    """faces/STEM.xml goes with STEM.fap: lod, a Digital Item, one decision per profile (run
    in this process, as a worker runs each task)."""
    from facecast.adaptation.context import read_context
    from facecast.adaptation.didl import read_item
    from facecast.batch.tasks import execute
    from facecast.codec.face_xml import write_face
    from facecast.codec.fba.codings import decode_fba
    from facecast.codec.fdp import decode_fdp
    from facecast.model.default_face import default_face

    root = write_catalogue(tmp_path / "catalogue", clips=1, corrupt=False)
    (root / "faces").mkdir()
    write_face(default_face(500), root / "faces" / "clip0.xml")
    catalogue = scan(root)
    assert [(a.shown, a.face and a.face.shown) for a in catalogue.animations] == \
        [("clips/clip0.fap", "faces/clip0.xml"), ("talk.fba", None)]
    tasks = [t for t in build_plan(catalogue, Options(profiles=PROFILES, placement="inplace"))
             if t.source != "talk.fba"]
    assert [t.step for t in tasks] == ["lod", "encode-plain", "encode-scalable", "package",
                                       "adapt-item", "adapt-item"]
    out = tmp_path / "out"
    rows = {t.key: execute(t, str(out)) for t in tasks}
    assert all(r["status"] == "ok" for rs in rows.values() for r in rs), rows
    assert read_item(out / "clips.clip0.didl.xml").stream("face").ref == "faces/clip0/clip0.fdp"
    for profile in PROFILES:
        folder = out / "clips/clip0" / profile
        decision = rows[f"adapt {profile} clips/clip0.fap"][0]["decision"]
        face = decode_fdp((folder / "clip0.fdp").read_bytes())
        seq = decode_fba((folder / "clip0.fba").read_bytes())
        assert face.n_triangles(face.n_levels - 1) == int(decision["triangles"])
        assert seq.fps == float(decision["fps"])
        limit = read_context(profile).triangle_rate  # the renderer's triangles per second
        assert int(decision["triangles"]) * seq.fps <= limit
        assert read_item(folder / "clip0.didl.xml").stream("face").ref == "clip0.fdp"
    for row in rows["adapt pc clips/clip0.fap"]:
        assert row["face"] == "faces/clip0.xml"
        assert row["face_sha256"] == file_sha256(root / "faces" / "clip0.xml")


def test_a_rerun_redoes_a_task_whose_input_or_output_changed(runs, tmp_path):
    """What a rerun skips: recorded ok, input unchanged, outputs of the recorded size."""
    import shutil
    from dataclasses import replace

    from facecast.batch.manifest import Manifest
    from facecast.batch.runner import skipped_rows

    root, tasks, done = runs
    out = tmp_path / "out"
    shutil.copytree(done["one"][0], out)
    manifest = Manifest(out)
    by_key = {t.key: t for t in tasks}
    encode, adapt = by_key["encode-scalable clips/clip1.fap"], by_key["adapt pc clips/clip1.fap"]
    assert [r["status"] for r in skipped_rows(encode, manifest, out, {})] == ["skipped"] * 3
    assert skipped_rows(by_key[f"encode-plain {CORRUPT}"], manifest, out, {}) is None  # failed
    with open(out / adapt.outputs[0], "ab") as handle:  # an output not as recorded
        handle.write(b"\0")
    assert skipped_rows(adapt, manifest, out, {}) is None
    changed = tmp_path / "clip1.fap"
    changed.write_bytes((root / "clips" / "clip0.fap").read_bytes())  # another input
    moved = replace(encode, inputs=(str(changed),))
    assert skipped_rows(moved, manifest, out, {}) is None
    other = replace(encode, params=(("segment_frames", "100"),))
    assert skipped_rows(other, manifest, out, {}) is None  # another option


def test_previews_on_the_animation_face_or_the_built_in_one(tmp_path):
    """--render: every animation gets a preview per profile, as the profile shows faces (3D or
    2D video, or SVG), on its own face when it has one and on the built-in face otherwise;
    each video holds the adapted stream's frames and moves."""
    import av
    from lxml import etree

    from facecast.batch.tasks import execute
    from facecast.codec.face_xml import write_face
    from facecast.codec.fba.codings import decode_fba
    from facecast.model.default_face import default_face

    root = write_catalogue(tmp_path / "catalogue", clips=1, frames=12, corrupt=False)
    (root / "faces").mkdir()
    write_face(default_face(500), root / "faces" / "clip0.xml")
    profiles = ("pc", "pda", "phone-svg")
    tasks = build_plan(scan(root), Options(profiles=profiles, placement="inplace",
                                           render=True, preview_size=(160, 120)))
    previews = [t for t in tasks if t.step.startswith("preview")]
    assert sorted((t.source, t.profile, t.step) for t in previews) == sorted(
        [(s, p, "preview") for s in ["clips/clip0.fap"] for p in profiles]
        + [("talk.fba", p, "preview-default") for p in profiles])
    out = tmp_path / "out"
    for task in tasks:
        rows = execute(task, str(out))
        assert all(r["status"] == "ok" for r in rows), rows
    for task in previews:
        (made,) = task.outputs
        path = out / made
        adapted = next(t for t in tasks if t.key == task.deps[0])
        seq = decode_fba((out / next(o for o in adapted.outputs if o.endswith(".fba")))
                         .read_bytes())
        if task.profile == "phone-svg":
            assert path.suffix == ".svg"
            svg = etree.parse(str(path)).getroot()
            assert svg.tag.endswith("svg") and svg.get("width") == "160"
            assert svg.find(".//{http://www.w3.org/2000/svg}animate") is not None
            continue
        assert path.suffix == ".mp4"
        with av.open(str(path)) as video:
            frames = [f.to_ndarray(format="gray") for f in video.decode(video=0)]
        assert len(frames) == seq.n_frames
        assert frames[0].shape == (120, 160)
        assert max(abs(f.astype(int) - frames[0]).mean() for f in frames) > 0.05  # it moves
