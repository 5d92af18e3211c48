"""Streaming video output (H.264 MP4 through imageio-ffmpeg) and espeak-ng speech tracks.

``VideoWriter`` pipes each frame straight to an ffmpeg process, so memory stays flat however
long the video; it writes to a temporary file beside the target and renames it into place
only when the whole video (and, when given, its audio track) was written, so a failed run
never leaves a half-written file at the target path.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import tempfile
import wave
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from twin.atomic import atomic_write_bytes, publish

SAMPLE_RATE = 22050
DEFAULT_VOICES = {"robot": "en+m3", "patient": "en+f2"}
GIF_MAX_WIDTH = 480
GIF_MAX_FPS = 12


def ffmpeg_exe() -> str:
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


class VideoWriter:
    """Write RGB frames (height, width, 3) uint8 to ``path`` (.mp4, or .gif).

    ``crf`` sets the H.264 quality (lower is better; 18-23 is visually good). ``audio``: a WAV
    muxed in as AAC on close. ``gif``: also write a small GIF (at most 480 px wide, 12 fps).
    ``png_dir``: also dump every frame as ``frame_000000.png``. Use as a context manager: an
    exception inside the ``with`` block discards the video."""

    def __init__(self, path: str | os.PathLike[str], fps: float = 30, size: tuple[int, int] = (960, 540),
                 *, audio: str | os.PathLike[str] | None = None, crf: int = 20,
                 gif: str | os.PathLike[str] | None = None, png_dir: str | os.PathLike[str] | None = None,
                 preset: str = "medium"):
        self.path = Path(path)
        try:
            self.fps = float(fps)
        except (TypeError, ValueError):
            raise ValueError(f"fps must be a number, got {fps!r}") from None
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise ValueError(f"fps must be > 0, got {fps!r}")
        try:
            width, height = (int(v) for v in size)
        except (TypeError, ValueError):
            raise ValueError(f"size must be (width, height), got {size!r}") from None
        if width < 16 or height < 16 or width % 2 or height % 2:
            raise ValueError(f"size must be even and at least 16x16 (H.264 yuv420p), got {width}x{height}")
        self.size = (width, height)
        suffix = self.path.suffix.lower()
        if suffix not in (".mp4", ".gif"):
            raise ValueError(f"video path must end in .mp4 or .gif, got {self.path.name!r}")
        self.audio = Path(audio) if audio is not None else None
        if self.audio is not None and not self.audio.is_file():
            raise ValueError(f"audio file not found: {self.audio}")
        self.gif = Path(gif) if gif is not None else (self.path if suffix == ".gif" else None)
        self.png_dir = Path(png_dir) if png_dir is not None else None
        for target in (self.path, self.gif):
            if target is not None:
                _check_writable_dir(target.parent)
        if self.png_dir is not None:
            try:
                self.png_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise ValueError(f"cannot create frame folder {self.png_dir}: {exc}") from None
            _check_writable_dir(self.png_dir)
        self.crf, self.preset = int(crf), preset
        self.frames = 0
        self._closed = False
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=".part.mp4", dir=self.path.parent)
        os.close(fd)
        self._tmp = Path(tmp)
        self._temps: list[Path] = [self._tmp]
        self._gen = None

    # writing -------------------------------------------------------------------------------
    def _start(self) -> None:
        import imageio_ffmpeg

        self._gen = imageio_ffmpeg.write_frames(
            str(self._tmp), self.size, fps=self.fps, codec="libx264", pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p", quality=None, bitrate=None, macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=["-crf", str(self.crf), "-preset", self.preset, "-movflags", "+faststart"])
        self._gen.send(None)

    def write(self, frame: np.ndarray) -> None:
        """Encode one RGB frame; it must match ``size`` exactly, as uint8 (H, W, 3)."""
        if self._closed:
            raise ValueError("write() on a closed VideoWriter")
        frame = np.asarray(frame)
        width, height = self.size
        if frame.dtype != np.uint8:
            raise ValueError(f"frames must be uint8, got {frame.dtype}")
        if frame.shape != (height, width, 3):
            raise ValueError(f"frame shape {frame.shape} does not match the video's ({height}, {width}, 3)")
        if self._gen is None:
            self._start()
        self._gen.send(np.ascontiguousarray(frame))
        if self.png_dir is not None:
            import cv2

            name = self.png_dir / f"frame_{self.frames:06d}.png"
            if not cv2.imwrite(str(name), frame[..., ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 1]):
                raise OSError(f"could not write {name}")
        self.frames += 1

    # closing -------------------------------------------------------------------------------
    def close(self) -> Path:
        """Finish the encode, mux the audio, and move the result into place."""
        if self._closed:
            return self.path
        self._closed = True
        try:
            if self.frames == 0:
                raise ValueError("no frames were written")
            self._gen.close()
            self._gen = None
            result = self._tmp
            if self.audio is not None:
                result = self._mux(result)
            if self.gif is not None:
                self._make_gif(result)
            if self.path.suffix.lower() == ".mp4":
                publish(result, self.path)
        except BaseException:
            self._cleanup()
            raise
        self._cleanup()
        return self.path

    def abort(self) -> None:
        """Stop without producing a video (removes the temporary files)."""
        self._closed = True
        self._cleanup()

    def _cleanup(self) -> None:
        if self._gen is not None:
            try:
                self._gen.close()
            except Exception:
                pass
            self._gen = None
        for tmp in self._temps:
            tmp.unlink(missing_ok=True)

    def _temp(self, suffix: str) -> Path:
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=suffix, dir=self.path.parent)
        os.close(fd)
        self._temps.append(Path(tmp))
        return Path(tmp)

    def _mux(self, video: Path) -> Path:
        out = self._temp(".mux.mp4")
        cmd = [ffmpeg_exe(), "-y", "-loglevel", "error", "-i", str(video), "-i", str(self.audio),
               "-map", "0:v:0", "-map", "1:a:0", "-c:v", "copy", "-c:a", "aac", "-b:a", "96k",
               "-t", f"{self.frames / self.fps:.6f}", "-movflags", "+faststart", str(out)]
        _run(cmd, "muxing the audio")
        return out

    def _make_gif(self, video: Path) -> None:
        fps = min(self.fps, GIF_MAX_FPS)
        width = min(self.size[0], GIF_MAX_WIDTH)
        palette = self._temp(".palette.png")
        scale = f"fps={fps:g},scale={width}:-2:flags=lanczos"
        _run([ffmpeg_exe(), "-y", "-loglevel", "error", "-i", str(video), "-vf",
              f"{scale},palettegen=stats_mode=diff", "-update", "1", "-frames:v", "1", str(palette)], "GIF palette")
        gif_tmp = self._temp(".part.gif")
        _run([ffmpeg_exe(), "-y", "-loglevel", "error", "-i", str(video), "-i", str(palette),
              "-lavfi", f"{scale}[v];[v][1:v]paletteuse=dither=bayer:bayer_scale=4", "-f", "gif",
              str(gif_tmp)], "GIF encode")
        publish(gif_tmp, self.gif)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()
        else:
            self.close()

    def __del__(self) -> None:  # an unclosed writer never leaves temporaries behind
        try:
            if not self._closed:
                self.abort()
        except Exception:
            pass


def _check_writable_dir(folder: Path) -> None:
    if not folder.is_dir():
        raise ValueError(f"output folder does not exist: {folder}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"output folder is not writable: {folder}")


def _run(cmd: list[str], what: str) -> None:
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        tail = "\n".join(result.stderr.strip().splitlines()[-5:])
        raise RuntimeError(f"ffmpeg failed {what} (exit {result.returncode}): {tail}")


# --- speech -------------------------------------------------------------------------------------

def espeak_exe() -> str | None:
    return shutil.which("espeak-ng")


def read_wav(data: bytes) -> tuple[np.ndarray, int]:
    """Mono float samples (int16 scale) and the rate of a 16-bit WAV file's contents."""
    with wave.open(io.BytesIO(data)) as w:
        rate, channels, width = w.getframerate(), w.getnchannels(), w.getsampwidth()
        raw = w.readframes(w.getnframes())
    if width != 2:
        raise ValueError(f"expected 16-bit WAV from espeak-ng, got {8 * width}-bit")
    samples = np.frombuffer(raw, dtype="<i2").astype(np.float32)
    if channels > 1:
        samples = samples.reshape(-1, channels).mean(axis=1)
    return samples, rate


def resample(samples: np.ndarray, rate: int, target: int) -> np.ndarray:
    """Linear-interpolation resampling (speech for a video track or for analysis)."""
    if rate == target or samples.size == 0:
        return samples
    n = int(round(samples.size * target / rate))
    return np.interp(np.arange(n) * (rate / target), np.arange(samples.size), samples).astype(np.float32)


def wav_bytes(samples: np.ndarray, rate: int = SAMPLE_RATE) -> bytes:
    """Mono 16-bit WAV file contents for float or int16 ``samples``."""
    pcm = np.clip(np.round(np.asarray(samples, dtype=np.float64)), -32768, 32767).astype("<i2")
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm.tobytes())
    return buf.getvalue()


def espeak(exe: str, text: str, voice: dict, wav: Path, sample_rate: int) -> np.ndarray:
    """``text`` voiced by espeak-ng (``voice`` keys: ``voice``, ``rate_wpm`` default 150, ``pitch``
    default 50, ``amplitude``) through the temporary file ``wav``: float samples on the int16
    scale at ``sample_rate``."""
    cmd = [exe, "-w", str(wav), "-v", str(voice["voice"]), "-s", str(int(voice.get("rate_wpm", 150))),
           "-p", str(int(voice.get("pitch", 50)))]
    if "amplitude" in voice:
        cmd += ["-a", str(int(voice["amplitude"]))]
    result = subprocess.run([*cmd, "--", text], capture_output=True)
    if result.returncode != 0 or not wav.exists():
        raise RuntimeError(f"espeak-ng failed on {text[:40]!r} with voice {voice['voice']!r} "
                           f"(exit {result.returncode}): {result.stderr.decode(errors='replace')[-300:].strip()}")
    samples, rate = read_wav(wav.read_bytes())
    wav.unlink()
    return resample(samples, rate, sample_rate)


def synthesize_speech(segments: Sequence[tuple[float, str, str, dict]], duration_s: float,
                      path: str | os.PathLike[str], *, sample_rate: int = SAMPLE_RATE) -> bool:
    """Render ``(start_s, speaker, text, voice)`` segments with espeak-ng into one mono 16-bit
    WAV of ``duration_s`` at ``path`` (atomically). ``voice`` keys: ``rate_wpm`` (default 150),
    ``pitch`` (0-99, default 50), ``amplitude`` (0-200), ``voice`` (an espeak-ng voice, default
    ``en+m3`` for the robot, ``en+f2`` otherwise). Overlapping speech is mixed; a segment that
    starts before 0 loses its head. Returns False
    (writing nothing) where espeak-ng is not installed."""
    exe = espeak_exe()
    if exe is None:
        return False
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s!r}")
    total = int(round(duration_s * sample_rate))
    mix = np.zeros(total, np.float32)
    with tempfile.TemporaryDirectory(prefix="ameca-speech-") as tmp:
        seg_wav = Path(tmp) / "segment.wav"
        for start_s, speaker, text, voice in segments:
            text = " ".join(str(text).split())
            if not text or start_s >= duration_s:
                continue
            voice = dict(voice or {})
            voice.setdefault("voice", DEFAULT_VOICES.get(speaker, DEFAULT_VOICES["patient"]))
            samples = espeak(exe, text, voice, seg_wav, sample_rate)
            at = int(round(start_s * sample_rate))
            if at < 0:  # begun before the clip: its head is cut
                samples, at = samples[-at:], 0
            n = min(samples.size, total - at)
            if n > 0:
                mix[at:at + n] += samples[:n]
    atomic_write_bytes(path, wav_bytes(mix, sample_rate))
    return True
