"""Off-screen rendering of the twin (EGL, or OSMesa as a fallback)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence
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
