"""VideoWriter (streaming H.264), speech synthesis + muxing, and compose_frame."""

from __future__ import annotations

import math
import subprocess
import time
import tracemalloc
from pathlib import Path

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np
import pytest

import twin  # noqa: F401  (sets MUJOCO_GL)
from twin import video
from twin.render import FrameInfo, compose_frame, view_slots
from twin.video import VideoWriter, synthesize_speech, wav_bytes

FPS = 15
N = 45
W, H = 320, 240


def _frame(i: int, w: int = W, h: int = H) -> np.ndarray:
    f = np.zeros((h, w, 3), np.uint8)
    f[..., 0] = np.linspace(0, 255, w, dtype=np.uint8)[None, :]
    f[..., 1] = (i * 5) % 256
    x = (i * 7) % (w - 24)
    f[h // 3: 2 * h // 3, x:x + 24] = 255
    return f


def _write(path: Path, n: int = N, **kw) -> Path:
    with VideoWriter(path, fps=FPS, size=(W, H), **kw) as w:
        for i in range(n):
            w.write(_frame(i))
    return path


def _streams(path: Path) -> str:
    out = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
                         capture_output=True, text=True)
    return out.stderr


def test_mp4_decodes_with_exact_frames_size_duration(tmp_path):
    path = _write(tmp_path / "clip.mp4")
    frames = iio.imread(path)
    assert frames.shape == (N, H, W, 3)
    nframes, secs = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert nframes == N
    assert abs(secs - N / FPS) <= 1.0 / FPS
    meta = iio.immeta(path)
    assert meta["size"] == (W, H) and meta["codec"] == "h264"
    assert abs(meta["fps"] - FPS) < 1e-6
    for i in (0, N // 2, N - 1):  # not blank, and close to what was written
        assert frames[i].std() > 10
        assert np.abs(frames[i].astype(int) - _frame(i)).mean() < 6
    assert "Audio" not in _streams(path)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporaries left


def test_same_input_gives_identical_decoded_frames(tmp_path):
    a = iio.imread(_write(tmp_path / "a.mp4"))
    b = iio.imread(_write(tmp_path / "b.mp4"))
    assert a.shape == b.shape and np.array_equal(a, b)


def test_composite_frames_at_960x540(tmp_path):
    info = FrameInfo(t_s=1.0, speaker="robot", subtitle="Hello there.", item="PHQ-8 1/8: Interest")
    views = {name: np.full((h, w, 3), 60 + 40 * k, np.uint8)
             for k, (name, (x, y, w, h)) in enumerate(zip(("a", "b", "c"), view_slots((960, 540), 3)))}
    path = tmp_path / "comp.mp4"
    with VideoWriter(path, fps=10, size=(960, 540)) as w:
        for i in range(10):
            info.t_s = i / 10
            w.write(compose_frame(views, info))
    frames = iio.imread(path)
    assert frames.shape == (10, 540, 960, 3)


def test_gif_and_png_dump(tmp_path):
    _write(tmp_path / "clip.mp4", n=12, gif=tmp_path / "clip.gif", png_dir=tmp_path / "frames")
    gif = iio.imread(tmp_path / "clip.gif")
    assert gif.ndim == 4 and gif.shape[0] >= 8 and gif.shape[2] == W
    pngs = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert len(pngs) == 12
    assert np.array_equal(iio.imread(pngs[3])[..., :3], _frame(3))
    _write(tmp_path / "only.gif", n=6)
    assert iio.imread(tmp_path / "only.gif").shape[0] >= 4


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def test_memory_flat_over_3000_frames(tmp_path):
    frames = [_frame(i, 160, 120) for i in range(30)]
    start = time.perf_counter()
    with VideoWriter(tmp_path / "long.mp4", fps=30, size=(160, 120), preset="ultrafast") as w:
        for i in range(200):  # warm up the encoder pipe
            w.write(frames[i % 30])
        tracemalloc.start()
        rss0 = _rss_bytes()
        for i in range(3000):
            w.write(frames[i % 30])
        rss1 = _rss_bytes()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert peak < 5 * 2**20, f"Python allocations peaked at {peak / 2**20:.1f} MiB"
    assert rss1 - rss0 < 30 * 2**20, f"resident memory grew {(rss1 - rss0) / 2**20:.1f} MiB"
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "long.mp4"))[0] == 3200
    assert time.perf_counter() - start < 60


@pytest.mark.parametrize("kwargs, message", [
    ({"fps": 0}, "fps"), ({"fps": -5}, "fps"), ({"size": (321, 240)}, "even"),
    ({"size": (320, 241)}, "even"), ({"size": (8, 8)}, "at least"),
])
def test_bad_settings_raise(tmp_path, kwargs, message):
    args = {"fps": 15, "size": (W, H), **kwargs}
    with pytest.raises(ValueError, match=message):
        VideoWriter(tmp_path / "x.mp4", **args)
    assert not list(tmp_path.iterdir())


def test_bad_paths_raise(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        VideoWriter(tmp_path / "missing" / "x.mp4")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError):
        VideoWriter(blocker / "x.mp4")
    with pytest.raises(ValueError, match=".mp4 or .gif"):
        VideoWriter(tmp_path / "x.avi")
    with pytest.raises(ValueError, match="audio"):
        VideoWriter(tmp_path / "x.mp4", audio=tmp_path / "none.wav")


@pytest.mark.parametrize("bad", [
    np.zeros((H, W, 3), np.float32), np.zeros((H, W), np.uint8), np.zeros((H, W, 4), np.uint8),
    np.zeros((H + 2, W, 3), np.uint8),
])
def test_bad_frames_raise_and_leave_no_file(tmp_path, bad):
    path = tmp_path / "x.mp4"
    with pytest.raises(ValueError):
        with VideoWriter(path, fps=FPS, size=(W, H)) as w:
            for i in range(5):
                w.write(_frame(i))
            w.write(bad)
    assert not path.exists()
    assert not list(tmp_path.iterdir())  # temporaries removed too


def test_failed_run_keeps_previous_file(tmp_path):
    path = _write(tmp_path / "x.mp4", n=5)
    before = path.read_bytes()
    with pytest.raises(RuntimeError):
        with VideoWriter(path, fps=FPS, size=(W, H)) as w:
            w.write(_frame(0))
            raise RuntimeError("simulation crashed")
    assert path.read_bytes() == before
    with pytest.raises(ValueError, match="no frames"):
        VideoWriter(tmp_path / "empty.mp4").close()
    assert not (tmp_path / "empty.mp4").exists()


def test_audio_is_muxed(tmp_path):
    rate = 22050
    t = np.arange(int(rate * N / FPS)) / rate
    wav = tmp_path / "tone.wav"
    wav.write_bytes(wav_bytes(8000 * np.sin(2 * math.pi * 440 * t), rate))
    path = _write(tmp_path / "talk.mp4", audio=wav)
    info = _streams(path)
    assert "Audio: aac" in info and "Video: h264" in info
    assert imageio_ffmpeg.count_frames_and_secs(str(path))[0] == N


def test_synthesize_speech_without_espeak(tmp_path, monkeypatch):
    monkeypatch.setattr(video.shutil, "which", lambda name: None)
    out = tmp_path / "speech.wav"
    assert synthesize_speech([(0.0, "robot", "Hello.", {})], 2.0, out) is False
    assert not out.exists()


@pytest.mark.skipif(video.espeak_exe() is None, reason="espeak-ng is not installed")
def test_synthesize_speech_with_espeak(tmp_path):
    import wave

    out = tmp_path / "speech.wav"
    segs = [(0.2, "robot", "How have you been sleeping?", {"rate_wpm": 160, "pitch": 40}),
            (1.8, "patient", "Not very well.", {"rate_wpm": 140})]
    assert synthesize_speech(segs, N / FPS, out) is True
    with wave.open(str(out)) as w:
        assert w.getnchannels() == 1 and w.getsampwidth() == 2
        assert abs(w.getnframes() / w.getframerate() - N / FPS) < 1e-3
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2")
    assert np.abs(pcm[: int(0.15 * w.getframerate())]).max() == 0  # silent before the first start
    assert np.abs(pcm).max() > 1000
    path = _write(tmp_path / "talk.mp4", audio=out)
    assert "Audio: aac" in _streams(path)


# --- compose_frame ---------------------------------------------------------------------------

def _views(seed: int = 0):
    rng = np.random.default_rng(seed)
    return {name: rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
            for name, (x, y, w, h) in zip(("wide", "over_patient", "over_robot"), view_slots((960, 540), 3))}


def _info(**kw) -> FrameInfo:
    base = dict(t_s=42.0, item="PHQ-8 2/8: Feeling down, depressed, or hopeless", speaker="robot",
                subtitle="How often have you been bothered by feeling down?",
                timing=(16, 5, 0.6, 0.3, 1.0), rapport=0.6, wear={"neck_yaw_act": 0.5, "jaw_act": 1.2},
                timeline=[(30, 35, "robot"), (35, 36, "pause"), (36, 41, "patient"), (38, 38.2, "backchannel")],
                title="demo")
    return FrameInfo(**{**base, **kw})


def test_compose_frame_shape_and_determinism():
    views = _views()
    a = compose_frame(views, _info())
    assert a.shape == (540, 960, 3) and a.dtype == np.uint8
    assert np.array_equal(a, compose_frame(views, _info()))
    # the main view is visible in the composite (outside the overlay banner)
    x, y, w, h = view_slots((960, 540), 3)[0]
    assert np.array_equal(a[y + 100:y + 200, x + 100:x + 200], views["wide"][100:200, 100:200])


def test_subtitle_changes_pixels_in_subtitle_area():
    views = _views()
    a = compose_frame(views, _info(subtitle="How often have you been bothered by feeling down?"))
    b = compose_frame(views, _info(subtitle="Thank you, that is helpful to know."))
    _, _, mw, mh = view_slots((960, 540), 3)[0]
    sub_a, sub_b = a[mh:540 - 44, :mw], b[mh:540 - 44, :mw]
    assert (np.abs(sub_a.astype(int) - sub_b).sum(axis=2) > 30).sum() > 300
    assert np.array_equal(a[:mh], b[:mh])  # nothing else moved
    empty = compose_frame(views, _info(subtitle=""))
    assert (np.abs(empty[mh:540 - 44, :mw].astype(int) - sub_a).sum(axis=2) > 30).sum() > 300


def test_overlays_respond_to_values():
    views = _views()
    base = compose_frame(views, _info())
    assert not np.array_equal(base, compose_frame(views, _info(rapport=0.1)))
    assert not np.array_equal(base, compose_frame(views, _info(timing=(24, 9, 0.85, 0.7, 1.15))))
    assert not np.array_equal(base, compose_frame(views, _info(t_s=43.0)))  # cursor moves
    over = compose_frame(views, _info(wear={"neck_yaw_act": 1.5}))
    red = (over[..., 0] > 200) & (over[..., 1] < 100) & (over[..., 2] < 100)
    ok = compose_frame(views, _info(wear={"neck_yaw_act": 0.5}))
    red_ok = (ok[..., 0] > 200) & (ok[..., 1] < 100) & (ok[..., 2] < 100)
    side = slice(view_slots((960, 540), 3)[0][2], 960)
    assert red[288:, side].sum() > red_ok[288:, side].sum() + 50


def test_compose_frame_other_sizes_and_bad_views():
    frame = compose_frame({"v": np.zeros((100, 100, 3), np.uint8)}, FrameInfo(t_s=0.0), size=(1280, 720))
    assert frame.shape == (720, 1280, 3)
    with pytest.raises(ValueError):
        compose_frame({"v": np.zeros((100, 100), np.uint8)}, FrameInfo(t_s=0.0))


# --- the overlay at small sizes ------------------------------------------------------------------

JOINTS = ("neck_lower_pitch", "neck_lower_roll", "neck_yaw", "neck_upper_pitch", "neck_upper_roll", "eye_left_yaw",
          "eye_left_pitch", "eye_right_yaw", "eye_right_pitch", "lid_upper_left", "lid_lower_left", "lid_upper_right",
          "lid_lower_right", "brow_inner_left", "brow_outer_left", "brow_inner_right", "brow_outer_right",
          "nose_wrinkle", "lip_pucker_upper", "lip_upper_left", "lip_upper_center", "lip_upper_right",
          "lip_corner_left_stretch", "lip_corner_left_raise", "lip_corner_right_stretch", "lip_corner_right_raise",
          "jaw_pitch", "jaw_yaw", "lip_pucker_lower", "lip_lower_left", "lip_lower_center", "lip_lower_right")


def _layout(size, **kw):
    views = {name: np.full((h, w, 3), 90, np.uint8)
             for name, (x, y, w, h) in zip(("wide", "over_patient", "over_robot"), view_slots(size, 3))}
    texts = []
    frame = compose_frame(views, _info(**kw), size=size, texts=texts)
    return frame, texts


@pytest.mark.parametrize("size", [(640, 360), (960, 540), (1280, 720)])
def test_every_overlay_text_lies_inside_its_panel(size):
    from twin.render import gauge_label

    long_answer = ("I have been feeling pretty low most days, to be honest, it comes and goes, and some days "
                   "are much worse than others, I just do not really know what to say about it any more. " * 2)
    for k in range(0, len(JOINTS), 4):  # every actuator's gauge label, four at a time
        wear = {name: 0.3 + 0.3 * i for i, name in enumerate(JOINTS[k:k + 4])}
        _, texts = _layout(size, speaker="patient", subtitle=long_answer, wear=wear,
                           item="PCL-C 12/17: Feeling as if your future will somehow be cut short, " * 3)
        panels = {t.panel for t in texts}
        assert {"banner", "subtitle", "timeline", "gauges", "view wide"} <= panels
        for t in texts:
            x0, y0, x1, y1 = t.box
            px0, py0, px1, py1 = t.panel_box
            assert px0 <= x0 and py0 <= y0 and x1 <= px1 and y1 <= py1, (size, t)
            assert 0 <= x0 and 0 <= y0 and x1 <= size[0] and y1 <= size[1], (size, t)
            # Readable: at least 6 px high capitals (Hershey simplex: about 22 px at scale 1).
            assert 22 * t.font_scale >= 6.0, (size, t)
        drawn = [t.text for t in texts if t.panel == "gauges"]
        labels = [text for text in drawn[drawn.index("WEAR (budget share)") + 1:] if not text[0].isdigit()]
        order = sorted(wear, key=lambda name: -wear[name])  # gauges are drawn most used first
        assert len(labels) == len(order)
        for name, shown in zip(order, labels):  # each named in whole words or their short forms, never cut
            words, short = name.split("_"), gauge_label(name, lambda text: False).split()
            assert len(shown.split()) == len(words), (name, shown)
            assert all(w in (full, brief) for w, full, brief in zip(shown.split(), words, short)), (name, shown)
        assert any(t.text.endswith(" ...") for t in texts if t.panel == "banner")  # the long item says it goes on
        assert any(t.text.startswith("... ") for t in texts if t.panel == "subtitle")  # the latest words kept


def test_overlay_scales_with_the_frame():
    _, small = _layout((640, 360))
    _, large = _layout((960, 540))
    scale = {t.text: t.font_scale for t in large}
    for t in small:
        if t.text in scale:
            assert t.font_scale == pytest.approx(scale[t.text] * 2 / 3, rel=0.15), t.text
    wear_640 = next(t for t in small if t.text.startswith("neck"))
    assert wear_640.text == "neck yaw"  # short names stay whole
    _, texts = _layout((640, 360), wear={"neck_upper_pitch_act": 0.5})
    assert "neck up pitch" in [t.text for t in texts]  # 'neck upper pitch' does not fit at 640x360
