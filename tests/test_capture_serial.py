"""Live serial capture end to end on loopback: the line protocol, a simulated device on a pty
and on a TCP socket, garbage, corrupt lines, dropped frames and unplugging, and the commands."""

from __future__ import annotations

import threading
import time
import warnings

import numpy as np
import pytest

from facecast.capture.serial.live_markers import LiveMarkerSolver
from facecast.capture.serial.protocol import (
    LineError,
    crc16,
    fap_line,
    marker_line,
    parse_line,
    seal,
)
from facecast.capture.serial.reader import SerialReader
from facecast.capture.serial.simulate import (
    Noise,
    PtyLink,
    Simulator,
    SocketLink,
    parse_noise,
)
from facecast.capture.solve import solve
from facecast.capture.synthetic import face_markers
from facecast.cli import main
from facecast.codec.fap_text import read_fap, write_fap
from facecast.codec.fba import read_fba
from facecast.model.demo_animation import demo_animation
from facecast.model.fap_sequence import FapSequence
from facecast.mpeg4.faps import QUANT_STEPS
from tests.faces import animated_default_face

from .test_capture_loop import truth_sequence

FPS = 200.0  # played fast: the tests stay short


def on_grid() -> FapSequence:
    """The demo animation with whole values on the FBA quantiser's grid (QP multiples), so the
    bitstream carries exactly the integers the device sends."""
    seq = demo_animation()
    step = np.asarray(QUANT_STEPS, dtype=float)
    return FapSequence(np.round(seq.values / step) * step, seq.mask, seq.fps, seq.name,
                       frame_numbers=seq.frame_numbers)


# ---------------------------------------------------------------------- protocol
def test_crc16_is_ccitt_false():
    assert crc16(b"123456789") == 0x29B1  # the catalogued check value of CRC-16/CCITT-FALSE


def test_lines_by_hand():
    body = b"F,7,280,3=120,19=-40"
    line = b"$" + body + b"*" + f"{crc16(body):04X}".encode()
    got = parse_line(line + b"\r")
    assert (got.kind, got.counter, got.time_ms) == ("F", 7, 280.0)
    assert np.flatnonzero(got.faps.mask).tolist() == [2, 18]
    assert got.faps.values[2] == 120 and got.faps.values[18] == -40
    assert parse_line(b"\x00noise$$" + line).counter == 7  # resynchronised at the '$'
    bad = line.replace(b"120", b"121")
    with pytest.raises(LineError) as exc:
        parse_line(bad)
    assert exc.value.kind == "corrupt"
    for junk in (b"hello", b"$F,1,2,3=4", b""):
        with pytest.raises(LineError) as exc:
            parse_line(junk)
        assert exc.value.kind == "garbage"
    m = parse_line(seal("M,3,10.5,A=1/2/3,B=NaN//4").rstrip(b"\n"))
    assert m.markers["A"].tolist() == [1, 2, 3] and np.isnan(m.markers["B"][:2]).all()
    assert parse_line(seal("F,1,0,1=3/4/20/0").rstrip()).faps.visemes.tolist() == [3, 4, 20, 0]


def test_fap_line_round_trip():
    seq = on_grid()
    for k in (0, 50):
        frame = parse_line(fap_line(k, 40.0 * k, type("F", (), {
            "values": seq.values[k], "mask": seq.mask[k], "visemes": seq.visemes[k],
            "expressions": seq.expressions[k]})()).rstrip()).faps
        np.testing.assert_array_equal(frame.values[seq.mask[k]], seq.values[k][seq.mask[k]])
        np.testing.assert_array_equal(frame.mask, seq.mask[k])


def test_noise_spec():
    n = parse_noise("garbage=0.1,drop=0.02,unplug=40:0.5,unplug=90:1", seed=4)
    assert (n.garbage, n.drop, n.corrupt, n.unplug, n.seed) == (0.1, 0.02, 0.0,
                                                                ((40, 0.5), (90, 1.0)), 4)
    with pytest.raises(Exception, match="noise"):
        parse_noise("loud=1")


# ---------------------------------------------------------------------- end to end
def capture(link, url: str, seq: FapSequence, noise: Noise):
    """Play ``seq`` on ``link`` while a reader of ``url`` takes every frame."""
    gaps = []
    reader = SerialReader(url, on_gap=gaps.append)
    reader.open()
    done = threading.Event()
    out = {}

    def play():
        link.wait_reader(lambda: False)
        out["log"] = Simulator(seq, FPS, noise).play(link)
        time.sleep(0.15)
        done.set()

    thread = threading.Thread(target=play)
    thread.start()
    try:
        frames = list(reader.frames(seconds=20, stop=done.is_set))
    finally:
        thread.join()
        reader.close()
        link.close()
    return frames, out["log"], reader.stats, gaps


def check_capture(seq, frames, log, stats, gaps):
    got = {f.counter: f for f in frames}
    assert sorted(got) == log.sent  # every intact line, and nothing else
    for c in log.sent:  # exactly the values sent
        k = c
        assert np.array_equal(got[c].faps.mask, seq.mask[k])
        assert np.array_equal(got[c].faps.values[seq.mask[k]], seq.values[k][seq.mask[k]])
    assert stats.garbage == log.garbage
    assert stats.corrupt == len(log.corrupted)
    lost = sorted(log.dropped + log.corrupted + log.unplugged)
    reported = sorted(c for g in gaps if g.kind == "dropped"
                      for c in range(g.after + 1, g.before))
    assert reported == lost  # dropped frames reported at their counters, none silently
    assert stats.dropped == len(lost)
    numbers = [f.number for f in frames]
    assert numbers == [c - log.sent[0] for c in log.sent]  # gaps kept in the frame numbers


def test_pty_with_noise(tmp_path):
    seq = on_grid()
    link = PtyLink(str(tmp_path / "device"))
    noise = Noise(garbage=0.1, corrupt=0.05, drop=0.05, seed=11)
    frames, log, stats, gaps = capture(link, str(tmp_path / "device"), seq, noise)
    assert log.garbage and log.corrupted and log.dropped
    check_capture(seq, frames, log, stats, gaps)


@pytest.mark.parametrize("kind", ["pty", "socket"])
def test_unplugged_device_is_retried(tmp_path, kind):
    seq = on_grid()
    if kind == "pty":
        link = PtyLink(str(tmp_path / "device"))
        url = str(tmp_path / "device")
    else:
        link = SocketLink()
        url = link.name
    noise = Noise(drop=0.03, unplug=((40, 0.3),), seed=2)
    frames, log, stats, gaps = capture(link, url, seq, noise)
    assert log.unplugged[0] == 40 and len(log.unplugged) == round(0.3 * FPS)
    unplugged = [g for g in gaps if g.kind == "unplugged"]
    assert len(unplugged) == 1 and stats.reconnects == 1
    assert unplugged[0].after == max(c for c in log.sent if c < 40)
    assert unplugged[0].seconds >= 0.3
    check_capture(seq, frames, log, stats, gaps)


# ---------------------------------------------------------------------- the commands
@pytest.fixture
def device(tmp_path):
    """A socket device playing the on-grid animation to the first reader, in a thread."""
    seq = on_grid()
    link = SocketLink()
    out = {}

    def play():
        if link.wait_reader(lambda: False):
            out["log"] = Simulator(seq, FPS, Noise(garbage=0.05, drop=0.03, seed=1)).play(link)
            time.sleep(0.2)
            link.close()

    thread = threading.Thread(target=play, daemon=True)
    thread.start()
    yield seq, link.name, out
    link.close()
    thread.join(5)


@pytest.mark.parametrize("suffix", [".fba", ".fap"])
def test_capture_serial_command(device, tmp_path, capsys, suffix):
    seq, url, out = device
    path = tmp_path / f"out{suffix}"
    report = tmp_path / "serial.html"
    extra = ["--report", str(report)] if suffix == ".fap" else []
    code = main(["capture", "serial", url, "-o", str(path), "--seconds", "1.6", *extra])
    assert code == 0, capsys.readouterr().err
    log = out["log"]
    got = read_fba(path) if suffix == ".fba" else read_fap(path)
    sent = np.array(log.sent)
    assert got.n_frames == len(sent) and got.fps == FPS
    np.testing.assert_array_equal(got.frame_numbers, sent - sent[0])
    np.testing.assert_array_equal(got.values, seq.values[sent])  # exactly the values sent
    np.testing.assert_array_equal(got.mask, seq.mask[sent])
    err = capsys.readouterr().err
    first = log.dropped[0]
    assert f"counter frame {first}" in err or f"counter frames {first}.." in err
    if extra:  # the report's gap table names the dropped counters
        page = report.read_text()
        assert "<svg" in page and f"<td>{first}.." in page


def test_capture_serial_bad_port(tmp_path, capsys):
    out = tmp_path / "never.fba"
    assert main(["capture", "serial", str(tmp_path / "no-such-port"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no-such-port" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_simulate_loop_self_test(tmp_path, capsys):
    anim = tmp_path / "anim.fap"
    write_fap(on_grid()[:40], anim)
    code = main(["capture", "simulate", str(anim), "--port", "loop://", "--fps", "400",
                 "--noise", "garbage=0.2,drop=0.1", "--seed", "3"])
    said = capsys.readouterr().out
    assert code == 0, said
    assert "loop:// self-test" in said


# ---------------------------------------------------------------------- marker lines
def test_marker_lines_through_the_marker_pipeline():

    face, _ = animated_default_face()
    truth = truth_sequence()[:150]
    data, mapping = face_markers(face, truth)
    lines = [marker_line(k, k * 1000 / data.fps, {
        name: data.positions[k, j] * 1000 for j, name in enumerate(data.names)})
        for k in range(data.n_frames)]
    solver = LiveMarkerSolver(mapping, data.fps)
    live = []
    for raw in lines:
        line = parse_line(raw.rstrip())
        live += solver.push(line.counter, line.markers)
    assert [n for n, _ in live] == list(range(data.n_frames))
    need = solver.need
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        batch = solve(data, mapping, neutral=(0, need - 1)).sequence
    values = np.stack([f.values for _, f in live])
    mask = np.stack([f.mask for _, f in live])
    np.testing.assert_array_equal(mask, batch.mask)
    np.testing.assert_allclose(values, batch.values, atol=0.5)  # the printed mm: 0.1 um
    jaw = values[:, 2]
    assert np.corrcoef(jaw, truth.values[:, 2])[0, 1] > 0.99
