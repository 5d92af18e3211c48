"""Where the shipped models live, installed or in a source checkout."""

from __future__ import annotations

from pathlib import Path


def models_dir() -> Path:
    try:
        import ameca_models
    except ImportError:  # running from a source tree that was not installed
        return Path(__file__).resolve().parents[1] / "models"
    return Path(ameca_models.__file__).resolve().parent
