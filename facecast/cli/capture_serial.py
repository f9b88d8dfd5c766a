"""``facecast capture serial`` (a live serial device to a growing .fba or .fap file) and
``facecast capture simulate`` (an animation played as a serial device)."""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

from facecast.cli.common import (
    add_quiet,
    check_outputs,
    face_with_tables,
    note,
    output,
    read_animation,
)
from facecast.errors import FacecastError

OUTPUT_SUFFIXES = (".fba", ".fap")


def _writer(path: str, fps: float, args: argparse.Namespace):
    """The live writer of an output file, by its suffix."""
    if Path(path).suffix.lower() == ".fap":
        from facecast.codec.fap_live import LiveFapWriter

        return LiveFapWriter(path, fps, name=args.name)
    from facecast.codec.fba.live import LiveFbaWriter

    return LiveFbaWriter(path, fps, fap_quant=args.fap_quant, intra_period=args.intra_period)


class LiveWindow:
    """The player window showing frames as they arrive (each FAP held until it comes again),
    redrawn at most 30 times a second."""

    def __init__(self, face_path: str | None, fps: float) -> None:
        import numpy as np

        from facecast.model.fap_sequence import FapSequence
        from facecast.player.window import WindowPlayer

        if face_path:
            face = face_with_tables(face_path, announce=False)
        else:
            from facecast.animation.fat import build_fat
            from facecast.model.default_face import default_face

            face, _ = build_fat(default_face())
        self.held = FapSequence.zeros(1, fps=fps, active=())
        self.player = WindowPlayer(face, self.held, 640, 480, loop=False, fps=fps)
        self.player.open("facecast capture serial")
        self.np = np
        self.last = 0.0

    def show(self, number: int, faps) -> bool:
        """Hold a frame's FAPs and redraw when due; False once the window is closed."""
        held = self.held
        mask = faps.mask
        held.values[0, mask] = faps.values[mask]
        held.mask[0] |= mask
        if mask[0]:
            held.visemes[0] = faps.visemes
        if mask[1]:
            held.expressions[0] = faps.expressions
        now = time.perf_counter()
        if now - self.last >= 1 / 30:
            self.last = now
            values = self.player.deformer.effective_values(held)[0]
            self.player.draw_values(values, f"frame {number}  live  (Esc quits)")
        self.player.poll()
        return not self.player.state.quit

    def close(self) -> None:
        """Close the window."""
        from facecast.player.window import load_pygame

        load_pygame().display.quit()


def run_serial(args: argparse.Namespace) -> int:
    """Read a serial device's lines and write its frames as they arrive."""
    from facecast.capture.serial.reader import SerialPortError, SerialReader

    say = output(args).say
    code = 0
    if args.output is None and not args.window and not args.publish:
        raise FacecastError("give -o OUT.fba|OUT.fap, --window, --publish URL/NAME, or "
                            "several")
    if args.output is not None:
        if Path(args.output).suffix.lower() not in OUTPUT_SUFFIXES:
            raise FacecastError(f"{args.output}: the output must be a .fba or a .fap file")
    outputs = [p for p in (args.output, args.report) if p]
    if outputs:
        check_outputs(outputs, [p for p in (args.map, args.face) if p])
    if args.window:
        from facecast.player.window import display_available, load_pygame

        load_pygame()
        if not display_available():
            raise FacecastError("--window: no display to open a window on (DISPLAY is not "
                                "set)")
    if args.seconds is not None and not args.seconds > 0:
        raise FacecastError(f"--seconds {args.seconds:g}: must be above 0")
    solver_map = None
    if args.map:
        from facecast.capture.marker_map import read_marker_map
        from facecast.cli.common import input_source

        source = input_source(args.map)
        solver_map = read_marker_map(source.data(), source.name)

    log = None
    if args.report:
        from facecast.capture.serial.report import CaptureLog

        log = CaptureLog()

    def gap(g) -> None:
        if log is not None:
            log.gap(g)
        if not args.quiet:
            note(g.text())

    if args.output and Path(args.output).suffix.lower() == ".fba":
        from facecast.codec.fba.live import LiveEncoder

        LiveEncoder.warm_up()  # not at the first frame, while the device's lines pile up
    # the window before the port: a socket device starts sending as it is opened
    window = LiveWindow(args.face, args.fps or 25.0) if args.window else None
    reader = SerialReader(args.port, args.baud, retry_seconds=args.retry, on_gap=gap)
    try:
        reader.open()  # a port that does not exist: one line, exit 2, nothing written
    except FacecastError:
        if window is not None:
            window.close()
        raise
    quit_window = [False]
    say(f"reading {args.port} at {args.baud} baud"
        + (f" for {args.seconds:g} s" if args.seconds else " (Ctrl-C stops)"))
    writer = solver = publisher = None
    started = False
    skipped_markers = 0
    try:
        for frame in reader.frames(seconds=args.seconds, stop=lambda: quit_window[0]):
            if not started:
                started = True
                fps = args.fps or float(reader.stats.info.get("fps") or 0) or 25.0
                if args.output:
                    writer = _writer(args.output, fps, args)
                if args.publish:
                    from facecast.adaptation.live_client import Publisher

                    publisher = Publisher(args.publish, fps, fap_quant=args.fap_quant,
                                          wait=False)  # the device's lines go on
                    say(f"publishing to {args.publish}")
                if solver_map is not None:
                    from facecast.capture.serial.live_markers import LiveMarkerSolver

                    solver = LiveMarkerSolver(solver_map, fps, name=args.name)
            if log is not None:
                log.frame(frame)
            if frame.faps is not None:
                ready = [(frame.number, frame.faps)]
            elif solver is not None:
                ready = solver.push(frame.number, frame.markers or {})
            else:
                skipped_markers += 1
                if skipped_markers == 1:
                    note("marker lines need --map MAP to become FAPs: skipped")
                continue
            for number, faps in ready:
                if log is not None:
                    log.faps(number, faps)
                if writer is not None:
                    writer.write_frame(faps.values, faps.mask, number, faps.visemes,
                                       faps.expressions)
                if publisher is not None:
                    publisher.send(faps.values, faps.mask, number, faps.visemes,
                                   faps.expressions)
                if window is not None and not window.show(number, faps):
                    quit_window[0] = True
    except KeyboardInterrupt:
        pass
    except SerialPortError as exc:  # gone for good: what came so far is kept, whole
        if not started:
            raise
        note(f"{exc}: stopped")
        code = 1
    finally:
        reader.close()
        if writer is not None:
            writer.close()
        if publisher is not None:
            publisher.close()  # the live item ends for every subscriber
        if window is not None:
            window.close()
    stats = reader.stats
    if not started:
        raise FacecastError(f"{args.port}: no frame arrived"
                            + (f" in {args.seconds:g} s" if args.seconds else "")
                            + f" ({stats.garbage} garbage and {stats.corrupt} corrupt lines)")
    if writer is not None:
        say(f"wrote {args.output}  ({writer.frames} frames at {writer_fps(writer):g} fps)")
    say(f"  {stats.summary()}")
    if log is not None:
        from facecast.capture.report import write_report
        from facecast.capture.serial.report import serial_report

        write_report(serial_report(log, stats, args.port, fps), args.report)
        say(f"wrote {args.report}")
    if solver is not None and solver.unknown:
        note(f"markers not in the map, ignored: {', '.join(sorted(solver.unknown)[:8])}")
    return code


def writer_fps(writer) -> float:
    """The frame rate a live writer writes."""
    return getattr(writer, "fps", None) or writer.encoder.fps


def run_simulate(args: argparse.Namespace) -> int:
    """Play an animation as a serial device."""
    from facecast.capture.serial.simulate import Simulator, open_link, parse_noise

    say = output(args).say
    seq = read_animation(args.anim, reader="capture simulate")
    sim = Simulator(seq, args.fps, parse_noise(args.noise or "", args.seed))
    if args.port.startswith("loop://"):
        return _self_test(args, sim)
    if args.port == "pty" and "unplug" in (args.noise or ""):
        note("after an unplugging a new pty has a new path: use --port pty:LINK, a symlink "
             "the reader can reopen")
    link = open_link(args.port)
    plays = 0
    try:
        say(f"device on {link.name}  ({seq.n_frames} frames at {sim.fps:g} fps): "
            f"facecast capture serial {link.name} -o OUT.fba", "waiting for a reader ...")
        sys.stdout.flush()
        while link.wait_reader(lambda: False):
            log = sim.play(link)
            plays += 1
            say(f"played {len(log.sent)} frames ({len(log.dropped)} dropped, "
                f"{len(log.corrupted)} corrupted, {log.garbage} garbage lines, "
                f"{len(log.unplugged)} lost while unplugged)")
            if not args.loop:
                time.sleep(0.2)  # let the reader take the last line
                break
    except KeyboardInterrupt:
        pass
    finally:
        link.close()
    return 0


def _self_test(args: argparse.Namespace, sim) -> int:
    """loop:// lives in one process: play into it and read it back here."""
    import serial

    from facecast.capture.serial.reader import SerialReader
    from facecast.capture.serial.simulate import PortLink

    say = output(args).say
    port = serial.serial_for_url(args.port, timeout=0)
    reader = SerialReader(port)
    done = threading.Event()
    result = {}

    def play() -> None:
        result["log"] = sim.play(PortLink(port))
        time.sleep(0.1)
        done.set()

    thread = threading.Thread(target=play, daemon=True)
    thread.start()
    frames = sum(1 for _ in reader.frames(stop=done.is_set))
    thread.join()
    log = result["log"]
    say(f"loop:// self-test: {len(log.sent)} frames sent, {frames} read back",
        f"  {reader.stats.summary()}")
    return 0 if frames == len(log.sent) else 1


def register(kinds: argparse._SubParsersAction) -> None:
    """Add ``capture serial`` and ``capture simulate``."""
    s = kinds.add_parser(
        "serial", help="a live serial device to a .fba or .fap file, frame by frame",
        description="Read a device's protocol lines (docs/capture-serial.md: FAP values or "
        "marker coordinates with a frame counter and a CRC-16) from a serial port and write "
        "each frame as it arrives: the output is a complete stream whenever the capture "
        "stops. Garbage and corrupt lines are skipped and counted, dropped frames and "
        "unplugging are reported (and kept as gaps in the frame numbers); a lost port is "
        "reopened with back-off.")
    s.add_argument("port", metavar="PORT",
                   help="a serial device (/dev/ttyUSB0, COM3), socket://HOST:PORT, or any "
                   "pyserial URL")
    s.add_argument("--baud", type=int, default=115200, metavar="N",
                   help="baud rate (default 115200; unused by socket://)")
    s.add_argument("-o", "--output", metavar="OUT.fba|OUT.fap",
                   help="the growing output (a complete stream whenever the capture stops)")
    s.add_argument("--publish", metavar="URL/NAME",
                   help="also (or only) publish the frames as they arrive as a live item of "
                   "a facecast server, such as http://127.0.0.1:8080/live/NAME")
    s.add_argument("--window", action="store_true",
                   help="also (or only) show the frames on a face in the player window")
    s.add_argument("--face", metavar="FACE.xml",
                   help="--window: the face to show (default: the built-in face)")
    s.add_argument("--seconds", type=float, metavar="S",
                   help="stop after S seconds (default: at Ctrl-C)")
    s.add_argument("--map", metavar="MAP",
                   help="marker map for marker lines (as capture markers; the first 0.2 s "
                   "must be the neutral face)")
    s.add_argument("--fps", type=float, metavar="N",
                   help="frame rate of the output (default: the device's I line, else 25)")
    s.add_argument("--fap-quant", type=int, default=1, metavar="Q",
                   help=".fba: quantiser scale 1..31 (default 1)")
    s.add_argument("--intra-period", type=int, default=0, metavar="N",
                   help=".fba: an intra frame at least every N frames (default 0: when needed)")
    s.add_argument("--retry", type=float, default=30.0, metavar="S",
                   help="how long a lost port is retried before giving up (default 30 s)")
    s.add_argument("--report", metavar="REPORT.html",
                   help="also write an HTML page: the FAP curves with the dropped and lost "
                   "stretches shaded, the arrival timing, the gaps and the skipped lines")
    s.add_argument("--name", default="facecast serial", help="name of the animation")
    add_quiet(s)
    s.set_defaults(func=run_serial)

    m = kinds.add_parser(
        "simulate", help="play an animation as a serial device (pty, socket:// or loop://)",
        description="Play an animation as a device speaking the serial line protocol, to "
        "test a set-up without hardware: on a pseudo-terminal (--port pty, or pty:LINK for a "
        "fixed symlink; its path is printed), a TCP server (--port socket://HOST:PORT), or "
        "loop:// (a self-test inside this process). FAP values are sent as whole FAPU.")
    m.add_argument("anim", metavar="ANIM.fap", help="the animation (.fap or .fba)")
    m.add_argument("--port", required=True, metavar="PORT",
                   help="pty, pty:LINK, socket://HOST:PORT, loop:// or a serial device")
    m.add_argument("--fps", type=float, metavar="N",
                   help="frames per second (default: the animation's)")
    m.add_argument("--noise", metavar="SPEC",
                   help="faults: garbage=RATE,corrupt=RATE,drop=RATE (per frame, 0..1) and "
                   "unplug=FRAME:SECONDS (repeatable)")
    m.add_argument("--seed", type=int, default=0, help="seed of the noise (default 0)")
    m.add_argument("--loop", action="store_true",
                   help="play again for the next reader (default: play once)")
    add_quiet(m)
    m.set_defaults(func=run_simulate)

