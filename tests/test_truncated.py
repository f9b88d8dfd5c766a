"""Interrupted inputs (issue 17, section 4): every kind of file facecast reads, cut short at
many places, gives a clear error (exit 2) or, where the cut happens to fall between whole
records, a valid smaller file (exit 0), never a traceback; and a server connection dropped
mid-response makes `fetch` report it and write nothing."""

from __future__ import annotations

import shutil
import socket
import threading
from pathlib import Path

import pytest

from facecast.cli import main

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data"


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """One valid file of each kind the readers take, made by facecast's own writers or read
    from ../shared/data."""
    from facecast.codec.face_xml import face_to_xml
    from facecast.codec.fap_text import write_fap
    from facecast.model.default_face import default_face
    from tests.conftest import all_faps_sequence
    from tests.didl_faces import write_streams

    d = tmp_path_factory.mktemp("kinds")
    write_fap(all_faps_sequence(40), d / "a.fap")
    assert main(["encode", str(d / "a.fap"), "-o", str(d / "arith.fba"), "-q"]) == 0
    assert main(["encode", str(d / "a.fap"), "--coding", "dct", "-o", str(d / "dct.fba"),
                 "-q"]) == 0
    assert main(["encode", str(d / "a.fap"), "--scalable", "-o", str(d / "scal.fba"),
                 "--gbsd", str(d / "scal.gbsd.xml"), "-q"]) == 0
    (d / "face.xml").write_bytes(face_to_xml(default_face(500)))
    write_streams(d, triangles=1000, frames=20)  # face.fdp, anim.fba, gBSDs and AQoS
    assert main(["package", str(d / "face.fdp"), str(d / "anim.fba"), "-o",
                 str(d / "talk.didl.xml"), "-q"]) == 0
    from importlib import resources

    ued = resources.files("facecast.schemas").joinpath("ued", "pda.xml").read_bytes()
    (d / "pda.ued.xml").write_bytes(ued)
    out = {"fap": d / "a.fap", "fba arithmetic": d / "arith.fba", "fba dct": d / "dct.fba",
           "fba scalable": d / "scal.fba", "gbsd": d / "scal.gbsd.xml",
           "aqos": d / "scal.aqos.xml", "face": d / "face.xml", "fdp": d / "face.fdp",
           "didl": d / "talk.didl.xml", "ued": d / "pda.ued.xml"}
    for name in ("anger-q1.fba", "joy-q4-i25-planecodes.fba"):  # another encoder's streams
        if (SHARED / "fba" / name).is_file():
            shutil.copy(SHARED / "fba" / name, d / name)
            out[f"conformance {name}"] = d / name
    return out


def _cuts(size: int) -> list[int]:
    return sorted({c for c in (1, 2, 4, 8, 16, 33, 64, size // 5, size // 3, size // 2,
                               size * 2 // 3, size - 7, size - 1) if 0 < c < size})


@pytest.mark.parametrize("kind", ["fap", "fba arithmetic", "fba dct", "fba scalable", "gbsd",
                                  "aqos", "face", "fdp", "didl", "ued",
                                  "conformance anger-q1.fba",
                                  "conformance joy-q4-i25-planecodes.fba"])
def test_a_file_cut_short_is_an_error_or_a_smaller_file(files, tmp_path, capsys, kind):
    source = files[kind]
    data = source.read_bytes()
    # a cut file keeps its kind's name (a Digital Item's references beside it)
    for cut in _cuts(len(data)):
        target = tmp_path / source.name
        target.write_bytes(data[:cut])
        code = main(["info", str(target)])
        err = capsys.readouterr().err
        assert code in (0, 2), (kind, cut)
        if code == 2:
            assert "facecast: error:" in err and "Traceback" not in err, (kind, cut, err)
            assert len(err.splitlines()) <= 3, (kind, cut, err)
        if kind.startswith(("fba", "conformance")):
            code = main(["decode", str(target), "-o", str(tmp_path / "out.fap")])
            assert code in (0, 2), (kind, cut)
            if code == 2:
                assert not (tmp_path / "out.fap").exists()
            capsys.readouterr()


def test_fetch_reports_a_connection_dropped_mid_answer_and_writes_nothing(tmp_path, capsys):
    """A server that promises 100,000 bytes, sends 1,000 and closes."""
    pytest.importorskip("aiohttp")
    listener = socket.create_server(("127.0.0.1", 0))
    port = listener.getsockname()[1]

    def serve_once():
        conn, _ = listener.accept()
        with conn:
            conn.recv(65536)
            conn.sendall(b"HTTP/1.1 200 OK\r\nContent-Type: application/octet-stream\r\n"
                         b'X-Facecast-Decision: {"fps": "25"}\r\n'
                         b"Content-Length: 100000\r\n\r\n" + b"\0" * 1000)
        listener.close()

    thread = threading.Thread(target=serve_once, daemon=True)
    thread.start()
    out = tmp_path / "out.fba"
    code = main(["fetch", f"http://127.0.0.1:{port}/items/a", "--context", "pda", "-o",
                 str(out), "--timeout", "30"])
    thread.join(30)
    assert code == 2
    err = capsys.readouterr().err
    assert "facecast: error:" in err and "Traceback" not in err
    assert not out.exists() and not list(tmp_path.glob(".*tmp"))
