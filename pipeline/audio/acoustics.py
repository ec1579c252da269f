"""What a recording session does to a knock: its background noise, the room, the microphone's
response. Used by the augmentations (`pipeline.audio.augment`) and by the session-shift evaluation
(`training.shift`); every function is seeded through the generator it is given.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from pipeline.audio.reader import FRAME_SECONDS, frame_rms, impact_level_db

NOISE_FFT = 512  # frame of the background spectrum (32 ms at 16 kHz)
QUIETEST_SHARE = 0.2  # the background is measured on this share of a clip's quietest frames
SILENCE = 1e-12  # power below which a background counts as digital silence


def impact_start(audio: np.ndarray, rate: int) -> int:
    """First sample of the loudest 10 ms frame (the impact)."""
    frame = max(1, round(FRAME_SECONDS * rate))
    return int(np.argmax(frame_rms(audio, frame))) * frame


def quietest_frames(audio: np.ndarray, frame: int) -> np.ndarray:
    """The quietest `QUIETEST_SHARE` of the non-overlapping `frame`-sample frames (at least one)."""
    usable = max(1, audio.size // frame)
    frames = np.pad(audio, (0, max(0, usable * frame - audio.size)))[: usable * frame].reshape(usable, frame)
    power = np.mean(frames.astype(np.float64) ** 2, axis=1)
    keep = max(1, round(QUIETEST_SHARE * usable))
    return frames[np.argsort(power, kind="stable")[:keep]]


def background_spectrum(audio: np.ndarray) -> np.ndarray:
    """Mean power per frequency bin (NOISE_FFT // 2 + 1 bins) of the clip's quietest frames."""
    frames = quietest_frames(audio, NOISE_FFT) * np.hanning(NOISE_FFT)
    return np.mean(np.abs(np.fft.rfft(frames, axis=1)) ** 2, axis=0)


def background_level_db(audio: np.ndarray, rate: int) -> float:
    """Level of the clip's background (the median of its quietest 10 ms frames) relative to its
    impact, in dB."""
    frames = quietest_frames(audio, max(1, round(FRAME_SECONDS * rate)))
    power = float(np.median(np.mean(frames.astype(np.float64) ** 2, axis=1)))
    return 10 * np.log10(max(power, SILENCE)) - impact_level_db(audio, rate)


def coloured_noise(spectrum: np.ndarray, length: int, rng: np.random.Generator) -> np.ndarray:
    """Stationary noise of `length` samples whose power spectrum has the shape of `spectrum` (RMS 1,
    or silence for a silent spectrum)."""
    white = np.fft.rfft(rng.standard_normal(length))
    bins = np.linspace(0.0, 1.0, white.size)
    shape = np.sqrt(np.interp(bins, np.linspace(0.0, 1.0, spectrum.size), spectrum))
    noise = np.fft.irfft(white * shape, n=length)
    rms = float(np.sqrt(np.mean(noise**2)))
    return (noise / rms if rms > 0 else noise).astype(np.float32)


def at_level(noise: np.ndarray, audio: np.ndarray, rate: int, relative_db: float) -> np.ndarray:
    """`noise` (RMS 1) scaled to `relative_db` below (negative) or above the impact level of `audio`."""
    return noise * np.float32(10 ** ((impact_level_db(audio, rate) + relative_db) / 20))


def spectral_gate(audio: np.ndarray, floor_db: float) -> np.ndarray:
    """The clip with its own stationary background attenuated (by up to `-floor_db` dB): each
    short-time bin is scaled by a Wiener-like gain against the background spectrum."""
    noise = np.sqrt(background_spectrum(audio))[:, None]
    _, _, bins = signal.stft(audio, nperseg=NOISE_FFT, noverlap=3 * NOISE_FFT // 4, window="hann")
    magnitude = np.abs(bins) * NOISE_FFT / 2  # rfft scale, to compare with the background spectrum
    with np.errstate(over="ignore"):  # a near-silent bin's ratio overflows to inf: it gets the floor gain
        ratio = np.divide(noise, magnitude, out=np.ones_like(magnitude), where=magnitude > 0)
        gain = np.sqrt(np.clip(1.0 - 2.0 * ratio**2, 0.0, 1.0))
    gain = np.maximum(gain, 10 ** (floor_db / 20))
    _, cleaned = signal.istft(bins * gain, nperseg=NOISE_FFT, noverlap=3 * NOISE_FFT // 4, window="hann")
    return cleaned[: audio.size].astype(np.float32)


def room_impulse(
    rate: int, rt60_s: float, direct_to_reverb_db: float, rng: np.random.Generator
) -> np.ndarray:
    """A synthetic room response: the direct sound, then an exponentially decaying diffuse tail
    (reverberation time `rt60_s`) starting 1-5 ms later, whose energy is `direct_to_reverb_db` below
    the direct sound's; higher frequencies die away faster, as in a furnished room."""
    delay = round(rng.uniform(0.001, 0.005) * rate)
    length = delay + round(min(1.5 * rt60_s, 1.0) * rate)
    t = np.arange(length - delay) / rate
    low = rng.standard_normal(t.size) * np.exp(-6.91 * t / rt60_s)
    high = rng.standard_normal(t.size) * np.exp(-6.91 * t / (0.5 * rt60_s))
    sections = signal.butter(2, 2000, btype="lowpass", fs=rate, output="sos")
    tail = signal.sosfilt(sections, low) + (high - signal.sosfilt(sections, high))
    tail *= np.sqrt(10 ** (-direct_to_reverb_db / 10) / np.sum(tail**2))
    response = np.zeros(length)
    response[0] = 1.0
    response[delay:] += tail
    return response


def reverberate(audio: np.ndarray, response: np.ndarray) -> np.ndarray:
    """The clip played through `response`, cut to its own length (a recording cut at the same time)."""
    return signal.fftconvolve(audio.astype(np.float64), response)[: audio.size].astype(np.float32)


def biquad(kind: str, rate: int, hz: float, gain_db: float, q: float = 0.707) -> np.ndarray:
    """One second-order section (RBJ audio EQ cookbook): "low_shelf", "high_shelf" or "peak"."""
    amplitude, w0 = 10 ** (gain_db / 40), 2 * np.pi * hz / rate
    alpha, cos = np.sin(w0) / (2 * q), np.cos(w0)
    if kind == "peak":
        b = [1 + alpha * amplitude, -2 * cos, 1 - alpha * amplitude]
        a = [1 + alpha / amplitude, -2 * cos, 1 - alpha / amplitude]
    else:
        sign = 1 if kind == "low_shelf" else -1
        root = 2 * np.sqrt(amplitude) * alpha
        b = [
            amplitude * ((amplitude + 1) - sign * (amplitude - 1) * cos + root),
            sign * 2 * amplitude * ((amplitude - 1) - sign * (amplitude + 1) * cos),
            amplitude * ((amplitude + 1) - sign * (amplitude - 1) * cos - root),
        ]
        a = [
            (amplitude + 1) + sign * (amplitude - 1) * cos + root,
            -sign * 2 * ((amplitude - 1) + sign * (amplitude + 1) * cos),
            (amplitude + 1) + sign * (amplitude - 1) * cos - root,
        ]
    return np.concatenate([np.array(b) / a[0], np.array(a) / a[0]])[None, :]


def equalise(audio: np.ndarray, sections: list[np.ndarray]) -> np.ndarray:
    """The clip through a cascade of biquads (a microphone's or preamp's response)."""
    return signal.sosfilt(np.concatenate(sections), audio.astype(np.float64)).astype(np.float32)
