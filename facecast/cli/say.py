"""``facecast say``: a talking face from text (speech, expressions, eyes and head, mixed)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from facecast.cli.common import add_quiet, animation_bytes, check_outputs, no_stdio, note, output
from facecast.errors import FacecastError

__all__ = ["register", "run"]


def run(args: argparse.Namespace) -> int:
    """Write the FAPs (and, with --audio, the speech) of a face saying the text."""
    from facecast.fileio import atomic_output
    from facecast.synthesis.espeak import espeak_available
    from facecast.synthesis.talk import talking_face

    say = output(args).say
    if args.output is None and not args.publish:
        raise FacecastError("give -o OUT.fap (or .fba), --publish URL/NAME, or both")
    if args.audio and args.output is None:
        raise FacecastError("--audio goes with -o OUT.fap")
    outputs = [p for p in (args.output, args.audio) if p]
    no_stdio(*outputs)
    if outputs:
        check_outputs(outputs, [])
    suffix = Path(args.output).suffix.lower() if args.output else ".fap"
    if suffix not in (".fap", ".fba"):
        raise FacecastError(f"{args.output}: -o must be a .fap (or .fba) file")
    if not (math.isfinite(args.fps) and 0 < args.fps <= 240):
        raise FacecastError(f"--fps {args.fps:g}: must be a frame rate above 0, at most 240")
    if args.seed is not None and args.seed < 0:
        raise FacecastError(f"--seed {args.seed}: must be 0 or more")
    talk = talking_face(args.text, fps=args.fps, rate_wpm=args.rate, emotions=args.emotion,
                        seed=args.seed, audio=bool(args.audio),
                        name=Path(args.output or "say").stem or "say")
    seq = talk.sequence
    if args.publish:
        publish_paced(seq, args.publish, say)
    if args.output is None:
        return 0
    data = animation_bytes(seq, args.output)
    # every output or none: the sound and the animation are renamed into place together
    with atomic_output(args.output, "wb") as anim:
        anim.write(data)
        if args.audio and talk.audio is not None:
            with atomic_output(args.audio, "wb") as sound:
                sound.write(talk.audio)
    words = sum(1 for p in talk.phonemes if p.base != "sil")
    say(f"wrote {args.output}  ({seq.n_frames} frames at {seq.fps:g} fps, {seq.duration:.2f} s; "
        f"{words} phonemes {'timed by espeak-ng' if talk.audio else 'from the text'}; "
        f"{len(seq.active_faps())} FAPs: lips and jaw, "
        + ("expressions, " if args.emotion else "") + "eyes, blinks, head)")
    if args.audio:
        if talk.audio is not None:
            say(f"wrote {args.audio}  (the speech, espeak-ng; with the face: facecast render "
                f"{args.output} --face FACE.xml --audio {args.audio} -o "
                f"{Path(args.output).stem}.mp4)")
        elif not espeak_available():
            note(f"no audio written: {args.audio} needs espeak-ng (Debian/Ubuntu: "
                 "apt-get install espeak-ng; macOS: brew install espeak-ng); the animation "
                 "is timed from the text alone")
    return 0


def publish_paced(seq, url: str, say) -> None:
    """Publish a sequence as a live item, each frame sent when it is due (as an agent
    speaking live)."""
    import time

    from facecast.adaptation.live_client import Publisher

    with Publisher(url, seq.fps) as publisher:
        say(f"publishing to {url}  ({seq.n_frames} frames at {seq.fps:g} fps, "
            f"{seq.duration:.2f} s)")
        start = time.perf_counter()
        try:
            for k in range(seq.n_frames):
                delay = start + k / seq.fps - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                publisher.send(seq.values[k], seq.mask[k], k, seq.visemes[k],
                               seq.expressions[k])
        except KeyboardInterrupt:
            pass
    say(f"published {publisher.frames} frames to {url}")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``say`` subcommand."""
    p = sub.add_parser(
        "say", help="a talking face from text: lips, expressions, eyes, head (.fap)",
        description="Make a talking face from English text: phonemes (the CMU dictionary, "
        "espeak-ng for unknown words), visemes and co-articulated lip and jaw FAPs with FAP 1, "
        "the expressions of --emotion, saccades and blinks in talking mode, and head motion "
        "from the speech's prosody (with --audio) or the text's phrasing, mixed so that speech "
        "owns the mouth. docs/synthesis-*.md describe each part.")
    p.add_argument("text", metavar="TEXT", help="what the face says (English)")
    p.add_argument("-o", "--output", metavar="OUT.fap",
                   help="the animation: .fap (or a .fba bitstream)")
    p.add_argument("--publish", metavar="URL/NAME",
                   help="also (or only) publish the frames, each when it is due, as a live "
                   "item of a facecast server, such as http://127.0.0.1:8080/live/NAME")
    p.add_argument("--audio", metavar="OUT.wav",
                   help="also write the speech as a WAV file (needs espeak-ng; the lips then "
                   "follow espeak-ng's own phoneme timing)")
    p.add_argument("--emotion", metavar="NAME:I@START[-END],...",
                   help="expressions over time, e.g. joy:0.6@0.5-2.0,surprise:1@3 "
                   "(docs/synthesis-mix.md)")
    p.add_argument("--rate", type=float, default=165.0, metavar="WPM",
                   help="speaking rate in words per minute (default 165)")
    p.add_argument("--seed", type=int, metavar="N",
                   help="random seed of the eyes and head: the same seed, the same animation")
    p.add_argument("--fps", type=float, default=25.0, metavar="N",
                   help="frame rate (default 25)")
    add_quiet(p)
    p.set_defaults(func=run)
