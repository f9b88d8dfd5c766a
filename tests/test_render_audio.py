"""render --audio: the video gains the clip as its sound track (AAC in MP4, Opus in WebM)."""

from __future__ import annotations

import wave

import numpy as np
import pytest

from facecast.cli import main
from facecast.errors import FacecastError
from facecast.player.video import probe_audio, probe_video, write_video
from tests.faces import animated_default_face


def write_wav(path, seconds: float, rate: int = 16000, channels: int = 1) -> None:
    """A tone of ``seconds`` as 16-bit PCM."""
    t = np.arange(int(round(seconds * rate))) / rate
    tone = (0.3 * np.sin(2 * np.pi * 440 * t) * 32767).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(np.repeat(tone, channels).tobytes())


def frames(n: int = 25) -> list[np.ndarray]:
    return [np.full((48, 64, 3), 8 * k, np.uint8) for k in range(n)]


@pytest.mark.parametrize("suffix,codec,rate,channels", [
    (".mp4", "aac", 16000, 1), (".webm", "opus", 44100, 2)])
def test_the_video_holds_the_clip_as_its_sound_track(tmp_path, suffix, codec, rate, channels):
    clip = tmp_path / "speech.wav"
    write_wav(clip, 1.3, rate, channels)
    out = tmp_path / f"talk{suffix}"
    assert write_video(frames(30), out, 25.0, audio=clip) == 30
    sound = probe_audio(out)
    assert sound.codec == codec and sound.channels == channels
    # an AAC or Opus frame holds 1024 (or 960 of 48 kHz) samples: the length is kept to one
    assert abs(sound.seconds - 1.3) <= 1024 / sound.sample_rate + 1e-9
    assert probe_video(out).frames == 30


def test_a_file_without_sound_stops_the_writer_and_leaves_nothing(tmp_path):
    silent = tmp_path / "silent.mp4"
    write_video(frames(5), silent, 25.0)
    with pytest.raises(FacecastError, match="holds no audio stream"):
        write_video(frames(5), tmp_path / "out.mp4", 25.0, audio=silent)
    assert not (tmp_path / "out.mp4").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["silent.mp4"]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A small face with its tables, a 10-frame jaw animation at 10 fps and a 1 s clip."""
    from facecast.codec.face_xml import write_face
    from facecast.codec.fap_text import write_fap
    from facecast.model.fap_sequence import FapSequence

    folder = tmp_path_factory.mktemp("inputs")
    face, _ = animated_default_face(1_000)
    write_face(face, folder / "face.xml")
    seq = FapSequence.zeros(10, fps=10.0, active=(3,))
    seq.values[:, 2] = np.linspace(0, 400, 10)
    write_fap(seq, folder / "jaw.fap")
    write_wav(folder / "speech.wav", 1.0, 22050)
    return folder


def render(inputs, out, *argv) -> int:
    return main(["render", str(inputs / "jaw.fap"), "--face", str(inputs / "face.xml"),
                 "--size", "96x72", "-o", str(out), *argv])


def test_render_audio_writes_the_sound_track(inputs, tmp_path, capsys):
    out = tmp_path / "talk.mp4"
    assert render(inputs, out, "--audio", str(inputs / "speech.wav")) == 0
    assert "AAC audio" in capsys.readouterr().out
    sound = probe_audio(out)
    assert sound.codec == "aac"
    assert abs(sound.seconds - 1.0) <= 1024 / sound.sample_rate + 1e-9
    assert probe_video(out).frames == 10


@pytest.mark.parametrize("target,audio,message", [
    ("frames", "speech.wav", "--audio"),
    ("talk.mp4", "missing.wav", "missing.wav"),
    ("talk.mp4", "jaw.fap", "jaw.fap"),
])
def test_render_audio_refuses_in_one_line_before_rendering(inputs, tmp_path, capsys, target,
                                                           audio, message):
    assert render(inputs, tmp_path / target, "--audio", str(inputs / audio)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert list(tmp_path.iterdir()) == []
