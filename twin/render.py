"""Off-screen rendering of the twin (EGL, or OSMesa as a fallback)."""

from __future__ import annotations

import os
import subprocess
import sys
import unicodedata
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from twin.atomic import atomic_write_bytes


class RenderUnavailable(RuntimeError):
    """No OpenGL context could be made for off-screen rendering."""


_BACKENDS = ("egl", "osmesa")


def _probe(backend: str) -> str | None:
    """Try a tiny off-screen render with ``backend`` in a child process; None if it works.

    MUJOCO_GL is read once, when mujoco is imported, so each backend is tried in its own
    process: a failing GL driver can also abort the process rather than raise."""
    code = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/>"
            "</worldbody></mujoco>'); r = mujoco.Renderer(m, 8, 8); r.update_scene(mujoco.MjData(m)); r.render()")
    env = {**os.environ, "MUJOCO_GL": backend}
    if backend == "osmesa":
        env["PYOPENGL_PLATFORM"] = "osmesa"
    try:
        result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "timed out"
    if result.returncode == 0:
        return None
    tail = [line for line in result.stderr.strip().splitlines() if line.strip()]
    return tail[-1] if tail else f"exit status {result.returncode}"


def check_gl() -> None:
    """Raise ``RenderUnavailable`` naming the backends tried and what to install."""
    current = os.environ.get("MUJOCO_GL", "egl")
    failures = {}
    for backend in (current, *[b for b in _BACKENDS if b != current]):
        problem = _probe(backend)
        if problem is None:
            if backend != current:
                failures[current] = failures.get(current, "failed")
                raise RenderUnavailable(
                    f"MUJOCO_GL={current} cannot render ({failures[current]}); MUJOCO_GL={backend} "
                    f"works: set MUJOCO_GL={backend} before starting")
            return
        failures[backend] = problem
    tried = "; ".join(f"{b}: {p}" for b, p in failures.items())
    raise RenderUnavailable(
        f"no OpenGL context for off-screen rendering (tried {tried}). Install Mesa's EGL "
        "(Debian: libegl1 libgl1-mesa-dri) or OSMesa (libosmesa6) and set MUJOCO_GL=egl or osmesa")


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # mujoco raises several types for a missing GL
        check_gl()  # raises with the backends tried when rendering is impossible
        raise RenderUnavailable(f"cannot create a {width}x{height} renderer: {exc}") from None


def render_views(model: mujoco.MjModel, data: mujoco.MjData, cameras: Sequence[str],
                 width: int = 640, height: int = 480) -> np.ndarray:
    """The named cameras' views side by side, as one RGB image."""
    renderer = make_renderer(model, width, height)
    try:
        frames = []
        for camera in cameras:
            renderer.update_scene(data, camera=camera)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return np.concatenate(frames, axis=1)


def write_png(path: str | os.PathLike[str], image: np.ndarray) -> Path:
    import imageio.v3 as iio

    return atomic_write_bytes(path, iio.imwrite("<bytes>", image, extension=".png"))


# --- composite frame ---------------------------------------------------------------------------
#
# Layout at 960x540 (every coordinate scales with the frame width):
#   +--------------------------------------+------------+
#   | main view (704x396)   [item banner]  | inset 1    |  256x144
#   |                                      +------------+
#   |                          [pip view]  | inset 2    |  256x144
#   +--------------------------------------+------------+
#   | speaker: subtitle (wrapped)          | timing     |
#   | timeline strip with "now" cursor     | rapport    |
#   |                                      | wear       |
#   +--------------------------------------+------------+
# views are taken in order: main, inset 1, inset 2, then an optional picture-in-picture in
# the main view's lower right corner. Views of another size are resized to their slot.

TIMING_LABELS = ("latency ds", "max wait s", "backch. rate", "interrupt tol", "immediacy")
TIMING_LOW = (10.0, 3.0, 0.40, 0.00, 0.85)
TIMING_HIGH = (24.0, 9.0, 0.85, 0.70, 1.15)
TIMELINE_WINDOW_S = 30.0

_COLORS = {  # RGB
    "robot": (120, 190, 255), "patient": (255, 190, 110), "pause": (110, 110, 118),
    "backchannel": (150, 235, 150), "text": (240, 240, 240), "dim": (170, 172, 178),
    "panel": (18, 20, 26), "bar_bg": (60, 63, 72), "ok": (90, 200, 120), "warn": (240, 190, 70),
    "bad": (235, 70, 60), "cursor": (255, 255, 255), "accent": (200, 160, 255),
}


@dataclass
class FrameInfo:
    t_s: float
    item: str = ""                 # e.g. "PHQ-8 2/8: Feeling down, depressed, or hopeless"
    speaker: str = ""              # "robot" | "patient" | ""
    subtitle: str = ""
    timing: tuple[float, float, float, float, float] | None = None
    rapport: float | None = None
    wear: dict[str, float] = field(default_factory=dict)      # actuator -> budget share (1.0 = on budget)
    timeline: list[tuple[float, float, str]] = field(default_factory=list)  # (start_s, end_s, kind)
    title: str = ""
    wear_title: str = "WEAR (budget share)"  # what the wear gauges show


def view_slots(size: tuple[int, int] = (960, 540), n_views: int = 3) -> list[tuple[int, int, int, int]]:
    """(x, y, width, height) of each view's slot in ``compose_frame``'s layout, in view order,
    so callers can render each view at exactly its slot's size (no resize)."""
    width, height = _check_size(size)
    s = width / 960.0
    side = int(round(256 * s))
    main_w = width - side
    main_h = int(round(main_w * 9 / 16))
    main_h = min(main_h, height - int(round(110 * s)))
    inset_h = int(round(side * 9 / 16))
    slots = [(0, 0, main_w, main_h), (main_w, 0, side, inset_h), (main_w, inset_h, side, inset_h)]
    pip_w = int(round(176 * s))
    pip_h = int(round(pip_w * 9 / 16))
    margin = int(round(8 * s))
    slots.append((main_w - pip_w - margin, main_h - pip_h - margin, pip_w, pip_h))
    return slots[:max(0, n_views)]


def _check_size(size) -> tuple[int, int]:
    width, height = (int(v) for v in size)
    if width < 320 or height < 180:
        raise ValueError(f"frame size {width}x{height} is too small (at least 320x180)")
    return width, height


def _ascii(text: str) -> str:
    """OpenCV's Hershey fonts draw ASCII only: fold accents and typographic punctuation."""
    text = (text.replace("\u2019", "'").replace("\u2018", "'").replace("\u201c", '"')
            .replace("\u201d", '"').replace("\u2013", "-").replace("\u2014", " - ").replace("\u2026", "..."))
    text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    return " ".join(text.split())


def _panel(img: np.ndarray, x0: int, y0: int, x1: int, y1: int, alpha: float = 0.6,
           color=_COLORS["panel"]) -> None:
    """Darken a rectangle towards ``color`` (semi-transparent panel), in place."""
    h, w = img.shape[:2]
    x0, y0, x1, y1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if x1 <= x0 or y1 <= y0:
        return
    import cv2

    roi = img[y0:y1, x0:x1]
    cv2.addWeighted(roi, 1.0 - alpha, np.full_like(roi, color), alpha, 0.0, dst=roi)


# Font scales are given at 960x540 and scale with the frame (its height, for frames at least 16:9
# wide; else its width), line widths too: at 640x360 the layout is the same at 2/3 size. The
# smallest, 0.42, is then about 6 px high, the least that stays readable.
SMALL, LABEL, HEAD = 0.42, 0.44, 0.46
# Joint-name words shortened where a gauge label would not fit (never cut mid-word).
_SHORT = {"upper": "up", "lower": "low", "left": "L", "right": "R", "center": "C", "corner": "crn",
          "stretch": "str", "pucker": "puck", "wrinkle": "wrk"}


@dataclass(frozen=True)
class TextBox:
    """One text as drawn: its panel's name and box, and its own box (x0, y0, x1, y1) in pixels."""
    panel: str
    panel_box: tuple[int, int, int, int]
    text: str
    box: tuple[int, int, int, int]
    font_scale: float
    thickness: int


class _Painter:
    def __init__(self, img: np.ndarray, scale: float, record: list | None = None):
        import cv2

        self.cv2, self.img, self.s, self.record = cv2, img, scale, record
        self.panel = ("frame", (0, 0, img.shape[1], img.shape[0]))

    def px(self, v: float) -> int:
        return int(round(v * self.s))

    def font(self, size: float, thick: int = 1) -> tuple[float, int]:
        return size * self.s, max(1, int(round(thick * self.s)))

    def text(self, text: str, x: float, y: float, size: float = 0.45, color="text", thick: int = 1) -> int:
        """Anti-aliased text with its baseline at (x, y); returns the width drawn."""
        cv2 = self.cv2
        rgb = _COLORS.get(color, color) if isinstance(color, str) else color
        scale, t = self.font(size, thick)
        cv2.putText(self.img, text, (int(x), int(y)), cv2.FONT_HERSHEY_SIMPLEX, scale, rgb, t, cv2.LINE_AA)
        (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, t)
        if self.record is not None:
            self.record.append(TextBox(self.panel[0], self.panel[1], text,
                                       (int(x), int(y) - h, int(x) + w, int(y) + base), scale, t))
        return w

    def text_width(self, text: str, size: float = 0.45, thick: int = 1) -> int:
        scale, t = self.font(size, thick)
        return self.cv2.getTextSize(text, self.cv2.FONT_HERSHEY_SIMPLEX, scale, t)[0][0]

    def fitted(self, text: str, max_w: int, size: float, floor: float = 0.8) -> float:
        """``size``, or down to ``floor`` of it, so that ``text`` fits ``max_w`` where it can."""
        low = size * floor
        while size > low and self.text_width(text, size) > max_w:
            size = max(low, size - 0.01)
        return size

    def rect(self, x0, y0, x1, y1, color, filled=True) -> None:
        rgb = _COLORS.get(color, color) if isinstance(color, str) else color
        self.cv2.rectangle(self.img, (int(x0), int(y0)), (int(x1), int(y1)), rgb,
                           -1 if filled else max(1, self.px(1)), self.cv2.LINE_AA)

    def line(self, p0, p1, color, thick: float = 1) -> None:
        rgb = _COLORS.get(color, color) if isinstance(color, str) else color
        self.cv2.line(self.img, (int(p0[0]), int(p0[1])), (int(p1[0]), int(p1[1])), rgb,
                      max(1, self.px(thick)), self.cv2.LINE_AA)

    def bar(self, x, y, w, h, frac, color, marks: Sequence[float] = ()) -> None:
        self.rect(x, y, x + w, y + h, "bar_bg")
        f = float(np.clip(frac, 0.0, 1.0))
        if f > 0:
            self.rect(x, y, x + max(1, int(round(w * f))), y + h, color)
        for m in marks:
            mx = x + int(round(w * m))
            self.line((mx, y - self.px(1)), (mx, y + h + self.px(1)), "text")

    def wrap(self, text: str, max_w: int, size: float) -> list[str]:
        words, lines, line = text.split(), [], ""
        for word in words:
            trial = f"{line} {word}".strip()
            if line and self.text_width(trial, size) > max_w:
                lines.append(line)
                line = word
            else:
                line = trial
        if line:
            lines.append(line)
        return lines


def gauge_label(name: str, fits: Callable[[str], bool]) -> str:
    """An actuator's gauge label: its words, shortened word by word (``_SHORT``) from the last
    until the label fits; never cut inside a word."""
    words = _ascii(name.removesuffix("_act").replace("_", " ")).split()
    for i in range(len(words) - 1, -1, -1):
        if fits(" ".join(words)):
            break
        words[i] = _SHORT.get(words[i], words[i])
    return " ".join(words)


def _fit(view: np.ndarray, w: int, h: int) -> np.ndarray:
    view = np.asarray(view)
    if view.ndim != 3 or view.shape[2] not in (3, 4) or view.dtype != np.uint8:
        raise ValueError(f"views must be (H, W, 3) uint8 images, got {view.shape} {view.dtype}")
    view = view[..., :3]
    if view.shape[:2] == (h, w):
        return view
    import cv2

    shrink = view.shape[0] > h or view.shape[1] > w
    return cv2.resize(view, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def compose_frame(views: Mapping[str, np.ndarray], info: FrameInfo,
                  size: tuple[int, int] = (960, 540), *, texts: list[TextBox] | None = None) -> np.ndarray:
    """One video frame: the views laid out as in ``view_slots`` plus the overlays. Deterministic:
    the same views and info give the same pixels. ``texts``, where given, receives a ``TextBox``
    for every text drawn (layout checks)."""
    width, height = _check_size(size)
    img = np.empty((height, width, 3), np.uint8)
    img[:] = (24, 26, 32)
    p = _Painter(img, min(width / 960.0, height / 540.0), texts)
    names = list(views)
    slots = view_slots((width, height), len(names))
    for name, (x, y, w, h) in zip(names, slots):
        img[y:y + h, x:x + w] = _fit(views[name], w, h)
    for i, (name, (x, y, w, h)) in enumerate(zip(names, slots)):
        if i > 0:  # thin border + label on the insets
            p.rect(x, y, x + w - 1, y + h - 1, (70, 74, 84), filled=False)
        p.panel = (f"view {name}", (x, y, x + w, y + h))
        label = _ascii(name.replace("_", " "))
        size_ = p.fitted(label, w - p.px(16), LABEL)
        lw = p.text_width(label, size_)
        _panel(img, x + p.px(4), y + h - p.px(24), x + p.px(12) + lw, y + h - p.px(4), 0.55)
        p.text(label, x + p.px(8), y + h - p.px(9), size_, "dim")

    main_w, main_h = slots[0][2:] if slots else view_slots((width, height), 1)[0][2:]
    side_x = main_w
    _draw_banner(p, img, info, main_w)
    _draw_subtitle(p, img, info, 0, main_h, main_w, height - main_h - p.px(44))
    _draw_timeline(p, img, info, p.px(10), height - p.px(40), main_w - p.px(20), p.px(32))
    inset = view_slots((width, height), 3)[2]
    _draw_gauges(p, img, info, side_x, inset[1] + inset[3], width - side_x, height)
    return img


def _draw_banner(p: _Painter, img, info: FrameInfo, main_w: int) -> None:
    title = _ascii(info.title)
    item = _ascii(info.item)
    clock = f"{int(info.t_s // 60):02d}:{info.t_s % 60:04.1f}"
    room = main_w - p.px(120)  # the clock's corner stays free
    lines = []
    if title:
        lines.append((title, p.fitted(title, room, HEAD), "dim"))
    if item:
        wrapped = p.wrap(item, room, 0.55)
        if len(wrapped) > 2:  # two lines at most: say that the item goes on
            wrapped = [wrapped[0], " ".join(p.wrap(" ".join(wrapped[1:]), room - p.text_width(" ...", 0.55),
                                                   0.55)[:1]) + " ..."]
        lines += [(line, 0.55, "text") for line in wrapped]
    h = p.px(10) + p.px(22) * max(1, len(lines))
    p.panel = ("banner", (0, 0, main_w, h))
    _panel(img, 0, 0, main_w, h, 0.55)
    y = p.px(22)
    for text, size, color in lines:
        p.text(text, p.px(10), y, size, color)
        y += p.px(22)
    cw = p.text_width(clock, 0.55)
    p.text(clock, main_w - cw - p.px(10), p.px(22), 0.55, "text")


def _draw_subtitle(p: _Painter, img, info: FrameInfo, x: int, y: int, w: int, h: int) -> None:
    img[y:y + h + p.px(44), x:x + w] = _COLORS["panel"]
    p.panel = ("subtitle", (x, y, x + w, y + h))
    speaker = info.speaker.strip().lower()
    text = _ascii(info.subtitle)
    if not text:
        return
    color = _COLORS.get(speaker, _COLORS["text"])
    label = {"robot": "Ameca", "patient": "Patient"}.get(speaker, speaker.title())
    size = 0.58
    step = p.px(25)
    lx = x + p.px(12)
    lw = p.text(f"{label}:", lx, y + p.px(26), size, color, 2) + p.px(8) if label else 0
    room = w - p.px(24) - lw
    lines = p.wrap(text, room, size)
    max_lines = max(1, (h - p.px(34)) // step + 1)
    if len(lines) > max_lines:  # keep the latest words on screen
        for k in range(max_lines, 0, -1):
            shown = p.wrap("... " + " ".join(lines[-k:]), room, size)
            if len(shown) <= max_lines:
                break
        lines = shown
    for i, line in enumerate(lines):
        p.text(line, lx + lw, y + p.px(26) + i * step, size, "text")


def _draw_timeline(p: _Painter, img, info: FrameInfo, x: int, y: int, w: int, h: int) -> None:
    t = float(info.t_s)
    window = TIMELINE_WINDOW_S
    p.panel = ("timeline", (x, y, x + w, y + h))
    _panel(img, x, y, x + w, y + h, 0.5, (40, 43, 52))
    p.text("robot", x + p.px(4), y + p.px(13), SMALL, "robot")
    p.text("patient", x + p.px(4), y + h - p.px(4), SMALL, "patient")
    x, w = x + p.px(56), w - p.px(60)
    start = 0.0 if t < 0.8 * window else t - 0.8 * window
    end = start + window

    def xs(v: float) -> int:
        return x + int(round((min(max(v, start), end) - start) / window * w))

    lane = {"robot": (y + p.px(3), y + h // 2 - p.px(2)), "patient": (y + h // 2 + p.px(2), y + h - p.px(3))}
    for s0, s1, kind in info.timeline:
        s1 = min(s1, t)
        if s1 < start or s0 > min(end, t):
            continue
        if kind == "pause":
            p.rect(xs(s0), y + h // 2 - p.px(2), xs(s1), y + h // 2 + p.px(1), "pause")
        elif kind in ("backchannel", "backchannel_late"):  # a late one: the nod landed after the patient resumed
            cx = xs(s0)
            color = _COLORS["backchannel" if kind == "backchannel" else "bad"]
            p.cv2.circle(img, (cx, y + p.px(8)), max(2, p.px(4)), color, -1, p.cv2.LINE_AA)
        elif kind in lane:
            y0, y1 = lane[kind]
            p.rect(xs(s0), y0, max(xs(s1), xs(s0) + 1), y1, kind)
    # second ticks every 5 s
    first = int(np.ceil(start / 5.0)) * 5
    for tick in range(first, int(end) + 1, 5):
        tx = xs(tick)
        p.line((tx, y + h - p.px(3)), (tx, y + h), "dim")
    cx = xs(t)
    p.line((cx, y - p.px(3)), (cx, y + h + p.px(2)), "cursor", 2)


def _draw_gauges(p: _Painter, img, info: FrameInfo, x: int, y: int, w: int, y_end: int) -> None:
    img[y:y_end, x:x + w] = _COLORS["panel"]
    p.panel = ("gauges", (x, y, x + w, y_end))
    pad = p.px(10)
    bx = x + p.px(104)
    bw = w - (bx - x) - p.px(46)
    label_w = bx - x - pad - p.px(4)
    row = p.px(19)
    cy = y + p.px(17)
    p.text("TIMING", x + pad, cy, HEAD, "accent")
    cy += p.px(5)
    if info.timing is not None:
        for label, v, lo, hi in zip(TIMING_LABELS, info.timing, TIMING_LOW, TIMING_HIGH):
            cy += row
            p.text(label, x + pad, cy, p.fitted(label, label_w, LABEL), "dim")
            p.bar(bx, cy - p.px(9), bw, p.px(9), (float(v) - lo) / (hi - lo), "robot")
            p.text(f"{float(v):.2f}" if hi < 5 else f"{float(v):.1f}", bx + bw + p.px(5), cy, SMALL, "text")
    else:
        cy += row
        p.text("-", x + pad, cy, LABEL, "dim")
    cy += row + p.px(3)
    p.text("rapport", x + pad, cy, LABEL, "dim")
    if info.rapport is not None:
        r = float(np.clip(info.rapport, 0.0, 1.0))
        color = tuple(int(round(a + (b - a) * r)) for a, b in zip(_COLORS["warn"], _COLORS["ok"]))
        p.bar(bx, cy - p.px(10), bw, p.px(10), r, color)
        p.text(f"{r:.2f}", bx + bw + p.px(5), cy, SMALL, "text")
    cy += row + p.px(3)
    title = _ascii(info.wear_title)
    p.text(title, x + pad, cy, p.fitted(title, w - 2 * pad, HEAD), "accent")
    cy += p.px(3)
    items = sorted(info.wear.items(), key=lambda kv: (-float(kv[1]), kv[0]))
    room = max(0, (y_end - cy - p.px(4)) // row)
    for name, share in items[:room]:
        cy += row
        share = float(share)
        color = "bad" if share > 1.0 else "warn" if share > 0.8 else "ok"
        label = gauge_label(name, lambda text: p.text_width(text, LABEL) <= label_w)
        p.text(label, x + pad, cy, p.fitted(label, label_w, LABEL, floor=0.6), "dim")
        p.bar(bx, cy - p.px(9), bw, p.px(9), share / 1.25, color, marks=(1 / 1.25,))
        p.text(f"{share:.2f}", bx + bw + p.px(5), cy, SMALL, "bad" if share > 1.0 else "text")
