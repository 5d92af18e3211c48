"""Atomic file writes: a reader never sees a half-written file."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def publish(tmp: str | os.PathLike[str], path: str | os.PathLike[str]) -> None:
    """Rename ``tmp`` onto ``path`` with ordinary (umask) permissions, not mkstemp's 0600."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    os.replace(tmp, path)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        publish(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def is_partial_write(name: str) -> bool:
    """Whether a file name is one of ``atomic_write_bytes``' temporaries (a write cut short)."""
    return name.startswith(".") and name.endswith(".tmp")


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_save_figure(fig, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """A matplotlib figure as PNG, written atomically; the figure is closed."""
    import io

    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    try:
        fig.savefig(buffer, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    return atomic_write_bytes(path, buffer.getvalue())


def finite_json(value):
    """``value`` with every non-finite float (NaN, ±inf) replaced by None, for strict JSON."""
    import math

    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    if hasattr(value, "tolist") and hasattr(value, "dtype"):  # numpy scalars and arrays
        return finite_json(value.tolist())
    return value


def atomic_write_json(path: str | os.PathLike[str], value, indent: int | None = 1) -> Path:
    """Strict JSON (no NaN or Infinity: they are written as null), atomically."""
    import json

    return atomic_write_text(path, json.dumps(finite_json(value), indent=indent, allow_nan=False) + "\n")


def read_format_json(path, fmt: str, what: str, command: str) -> dict:
    """A JSON object file tagged ``"format": fmt`` (a fitted model, a measurement); ValueError in
    one line naming the file (and ``command``, which writes it)."""
    import json

    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: no {what} ({command})") from None
    except (OSError, ValueError) as error:
        raise ValueError(f"{path} is not a readable {what} ({type(error).__name__})") from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise ValueError(f"{path}: format is not {fmt}")
    return data
