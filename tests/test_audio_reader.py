"""Reading clips by content: every format the source may hold, and clear errors for bad files."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from pipeline.audio.reader import AudioReadError, impact_level_db, read_clip

TARGET_RATE = 16000


def tone(rate: int, seconds: float = 0.5, channels: int = 2, hz: float = 440.0) -> np.ndarray:
    t = np.arange(round(rate * seconds)) / rate
    wave = 0.5 * np.sin(2 * np.pi * hz * t) * np.exp(-4 * t)
    return np.stack([wave] * channels, axis=1).astype(np.float32)


def dominant_hz(audio: np.ndarray, rate: int) -> float:
    spectrum = np.abs(np.fft.rfft(audio))
    return float(np.fft.rfftfreq(audio.size, 1 / rate)[np.argmax(spectrum)])


@pytest.mark.parametrize(
    ("file_format", "subtype", "rate", "channels"),
    [
        ("WAV", "PCM_16", 48000, 2),
        ("WAV", "PCM_24", 44100, 2),
        ("WAV", "PCM_32", 48000, 1),
        ("WAV", "FLOAT", 48000, 2),
        ("WAVEX", "PCM_16", 44100, 2),  # WAVE_FORMAT_EXTENSIBLE header
        ("WAVEX", "FLOAT", 48000, 1),
        ("OGG", "VORBIS", 44100, 2),
    ],
)
def test_every_format_decodes_to_mono_float32_at_the_project_rate(
    tmp_path, file_format, subtype, rate, channels
):
    path = tmp_path / "Clip_1.wav"  # the name says WAV whatever the content is
    sf.write(path, tone(rate, channels=channels), rate, format=file_format, subtype=subtype)
    clip = read_clip(path, TARGET_RATE)
    assert clip.audio.dtype == np.float32 and clip.audio.ndim == 1
    assert clip.audio.size == pytest.approx(TARGET_RATE * 0.5, abs=2)
    assert (clip.source_rate, clip.source_channels) == (rate, channels)
    assert clip.source_frames == round(rate * 0.5)
    assert dominant_hz(clip.audio, TARGET_RATE) == pytest.approx(440, abs=4)
    assert np.abs(clip.audio).max() == pytest.approx(0.5, abs=0.05)


def test_extensible_header_is_really_written_and_read(tmp_path):
    path = tmp_path / "extensible.wav"
    sf.write(path, tone(48000), 48000, format="WAVEX", subtype="PCM_24")
    assert sf.info(path).format == "WAVEX"
    assert read_clip(path, TARGET_RATE).source_rate == 48000


def test_stereo_is_averaged_to_mono(tmp_path):
    left_only = tone(48000)
    left_only[:, 1] = 0.0
    path = tmp_path / "left.wav"
    sf.write(path, left_only, 48000, subtype="PCM_16")
    assert np.abs(read_clip(path, 48000).audio).max() == pytest.approx(0.25, abs=0.01)


def test_corrupt_file_error_names_the_file_and_reason(tmp_path):
    path = tmp_path / "glass" / "Clip_3.wav"
    path.parent.mkdir()
    path.write_bytes(b"RIFF\x10\x00\x00\x00WAVEfmt garbage that is no audio")
    with pytest.raises(AudioReadError, match=r"glass/Clip_3\.wav: corrupt or unsupported audio"):
        read_clip(path, TARGET_RATE)


def test_zero_length_file_and_file_without_frames_are_errors(tmp_path):
    empty = tmp_path / "empty.wav"
    empty.write_bytes(b"")
    with pytest.raises(AudioReadError, match=r"empty\.wav: zero-length file"):
        read_clip(empty, TARGET_RATE)
    no_frames = tmp_path / "no_frames.wav"
    sf.write(no_frames, np.zeros((0, 1), np.float32), 48000)
    with pytest.raises(AudioReadError, match=r"no_frames\.wav: zero-length audio"):
        read_clip(no_frames, TARGET_RATE)


def test_impact_level_measures_the_loudest_moment():
    audio = np.zeros(16000, np.float32)
    audio[8000:8160] = 0.1  # 10 ms at amplitude 0.1 -> RMS 0.1 -> -20 dBFS
    assert impact_level_db(audio, 16000) == pytest.approx(-20.0, abs=0.1)
    assert impact_level_db(np.zeros(100, np.float32), 16000) == -np.inf
