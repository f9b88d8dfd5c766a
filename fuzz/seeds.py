"""Generated seed inputs for the harnesses: the encoders' and writers' own output (small default
face, a short animation, its streams, gBSDs, AQoS, marker files, serial lines).

    python -m fuzz.seeds OUTDIR [TARGET ...]     # writes OUTDIR/TARGET/NAME files

It runs in its own process, before the harness instruments facecast (modules imported before
instrumentation are not instrumented).
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from fuzz.support import data_setup, small_face, tiny_face

Seeds = dict[str, bytes]


def _sequence(frames: int = 30):
    from facecast.model.demo_animation import demo_animation

    seq = demo_animation(seconds=frames / 25.0, fps=25.0)
    return seq


def _fba(coding: str) -> Seeds:
    from facecast.codec.fba import encode_fba

    seq = _sequence()
    out = {f"{coding}-q1.fba": encode_fba(seq, coding=coding),
           f"{coding}-q4-i5-psc.fba": encode_fba(seq, coding=coding, fap_quant=4,
                                                 intra_period=5, plane_start_codes=True)}
    return out


def _scalable() -> Seeds:
    from facecast.codec.fba.scalable import encode_scalable

    return {"scalable.fba": encode_scalable(_sequence(40), segment_frames=10)[0]}


def _fap() -> Seeds:
    from facecast.codec.fap_text import format_fap

    text = format_fap(_sequence(8))
    return {"demo.fap": text.encode(), "demo-crlf.fap": text.replace("\n", "\r\n").encode()}


def _face_xml() -> Seeds:
    from facecast.codec.face_xml import face_to_xml

    return {"face.xml": face_to_xml(tiny_face())}


def _face2d_xml() -> Seeds:
    return {"face2d.xml": data_setup().face2d_xml}


def _fdp() -> Seeds:
    return {"face.fdp": data_setup().fdp}


def _didl() -> Seeds:
    return {"item.didl.xml": data_setup().didl}


def _gbsd() -> Seeds:
    s = data_setup()
    return {"anim.gbsd.xml": s.read("anim.gbsd.xml"), "face.gbsd.xml": s.read("face.gbsd.xml")}


def _ued() -> Seeds:
    return _schema_files("ued")


def _ucd() -> Seeds:
    return _schema_files("ucd")


def _schema_files(folder: str) -> Seeds:
    from importlib.resources import files

    return {p.name: p.read_bytes() for p in files("facecast.schemas").joinpath(folder).iterdir()
            if p.name.endswith(".xml")}


def _aqos() -> Seeds:
    s = data_setup()
    return {"anim.aqos.xml": s.read("anim.aqos.xml"), "face.aqos.xml": s.read("face.aqos.xml")}


def _mesh(suffix: str) -> Callable[[], Seeds]:
    def make() -> Seeds:
        from facecast.codec.mesh_files import save_meshes

        face = tiny_face()  # a coloured, textured skin and an eye
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"face{suffix}"
            save_meshes(list(face.meshes.values())[:2], path)
            return {path.name: path.read_bytes()}
    return make


def _feature_points() -> Seeds:
    face = small_face()
    rows = [(fp, b.mesh, b.vertex) for fp, b in sorted(face.feature_points.items())][:40]
    text = "# feature points\n" + "".join(f"{fp} {m} {v}\n" for fp, m, v in rows)
    js = "{" + ", ".join(f'"{fp}": {{"mesh": "{m}", "vertex": {v}}}' for fp, m, v in rows[:10])
    return {"points.txt": text.encode(), "points.json": (js + "}").encode()}


def _markers():
    from facecast.capture.readers import MarkerData

    rng = np.random.default_rng(3)
    pos = rng.normal(0, 50, (12, 4, 3))
    pos[3, 1] = np.nan
    return MarkerData(("nose", "chin", "lip_l", "lip_r"), pos, 60.0, np.arange(1, 13), "seed")


def _trc() -> Seeds:
    from facecast.capture.writers import trc_text

    return {"markers.trc": trc_text(_markers()).encode()}


def _csv() -> Seeds:
    from facecast.capture.writers import csv_text

    return {"markers.csv": csv_text(_markers()).encode(),
            "markers-comma.csv": csv_text(_markers(), delimiter=",").encode()}


def _c3d() -> Seeds:
    from facecast.capture.writers import write_c3d

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "markers.c3d"
        write_c3d(_markers(), path)
        return {path.name: path.read_bytes()}


def _serial_lines() -> list[bytes]:
    from facecast.capture.serial.protocol import FapFrame, fap_line, info_line, marker_line

    frame = FapFrame()
    frame.mask[[0, 1, 3, 4, 18, 30]] = True
    frame.values[[3, 4, 18, 30]] = [120, -40.5, 7, 300]
    frame.visemes[:] = [3, 7, 40, 1][:len(frame.visemes)]
    return [info_line(25.0, "seed device"), fap_line(0, 0.0, frame), fap_line(1, 40.0, frame),
            marker_line(2, 80.0, {"nose": np.array([1.0, 2.0, 3.0]),
                                  "chin": np.array([np.nan, np.nan, np.nan])})]


def _bodies() -> list[bytes]:
    """The lines' bodies (the harness adds '$' and the checksum)."""
    return [line.rstrip(b"\r\n")[1:-5] for line in _serial_lines()]


def _serial_line() -> Seeds:
    raw = {"raw.txt": b"!" + _serial_lines()[1].rstrip(b"\r\n")}
    return {**raw, **{f"line{i}.txt": body for i, body in enumerate(_bodies())}}


def _serial_stream() -> Seeds:
    return {"stream.txt": b"\n".join(_bodies()) + b"\n!garbage\n"}


def _livelink() -> Seeds:
    from facecast.interop.arkit import Take
    from facecast.interop.livelink import format_livelink

    rng = np.random.default_rng(1)
    take = Take(rng.uniform(0, 1, (4, 52)), rng.uniform(-0.4, 0.4, (4, 9)), np.ones(4, bool),
                np.arange(4), 30.0, "seed")
    return {"take.csv": format_livelink(take).encode()}


def _mediapipe() -> Seeds:
    import json

    from facecast.interop.arkit import MEDIAPIPE_NAMES

    cats = [{"index": i, "score": 0.5 if i == 25 else 0.0, "categoryName": n, "displayName": ""}
            for i, n in enumerate(MEDIAPIPE_NAMES)]
    js = [{"faceBlendshapes": [{"categories": cats, "headIndex": -1, "headName": ""}],
           "timestampMs": 1000 + 33.3 * k} for k in range(2)]
    header = "timestamp_ms," + ",".join(MEDIAPIPE_NAMES)
    csv = "\n".join([header, ",".join(["0"] + ["0.25"] * 52), ",".join(["33"] + ["0"] * 52)])
    return {"mp.json": json.dumps(js).encode(), "mp.csv": (csv + "\n").encode()}


def _openface() -> Seeds:
    aus = ["01", "02", "04", "05", "06", "07", "09", "10", "12", "14", "15", "17", "20", "23",
           "25", "26", "45"]
    cols = ["frame", "face_id", "timestamp", "confidence", "success"]
    cols += [f"pose_{k}" for k in ("Tx", "Ty", "Tz", "Rx", "Ry", "Rz")]
    cols += [f"AU{a}_r" for a in aus] + [f"AU{a}_c" for a in aus]
    rows = [", ".join(cols)]
    for k in range(3):
        v = {"frame": k + 1, "timestamp": k * 0.04, "confidence": 0.98, "success": 1,
             "pose_Tz": 500.0, "AU26_r": 2.0 * k}
        rows.append(", ".join(f"{v.get(c, 0):g}" for c in cols))
    return {"of.csv": ("\n".join(rows) + "\n").encode()}


#: target name -> the function writing its generated seeds (targets.py names the same keys)
GENERATORS: dict[str, Callable[[], Seeds]] = {
    "fba-arithmetic": lambda: _fba("arithmetic"),
    "fba-dct": lambda: _fba("dct"),
    "fba-scalable": _scalable,
    "fap": _fap,
    "face-xml": _face_xml,
    "face2d-xml": _face2d_xml,
    "fdp": _fdp,
    "didl": _didl,
    "gbsdtobin": _gbsd,
    "ued": _ued,
    "aqos": _aqos,
    "ucd": _ucd,
    "mesh-obj": _mesh(".obj"),
    "mesh-ply": _mesh(".ply"),
    "mesh-glb": _mesh(".glb"),
    "feature-points": _feature_points,
    "trc": _trc,
    "csv": _csv,
    "c3d": _c3d,
    "serial-line": _serial_line,
    "serial-stream": _serial_stream,
    "livelink": _livelink,
    "mediapipe": _mediapipe,
    "openface": _openface,
}


def write_seeds(outdir: str | Path, targets: list[str]) -> dict[str, Path]:
    """Write each target's generated seeds to OUTDIR/TARGET/; the folders written."""
    out = {}
    for name in targets:
        folder = Path(outdir) / name
        folder.mkdir(parents=True, exist_ok=True)
        for fname, data in GENERATORS[name]().items():
            (folder / fname).write_bytes(data)
        out[name] = folder
    return out


def main(argv: list[str]) -> int:
    """Command line: OUTDIR [TARGET ...] (default: every target)."""
    import warnings

    warnings.simplefilter("ignore")
    if not argv:
        print("usage: python -m fuzz.seeds OUTDIR [TARGET ...]", file=sys.stderr)
        return 2
    targets = argv[1:] or list(GENERATORS)
    for name, folder in write_seeds(argv[0], targets).items():
        print(f"{name}: {len(list(folder.iterdir()))} seeds in {folder}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
