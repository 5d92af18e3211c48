"""MJCF models shipped with ameca-sim (installed as the ``ameca_models`` package)."""

from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parent
