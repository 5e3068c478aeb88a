"""Writing a configuration: the resolved config as commented YAML (reading is
:func:`roughsense.config.load_config`)."""

from __future__ import annotations

import os
from pathlib import Path

from roughsense.config import Config, describe
from roughsense.io.atomic import atomic_write_text


def save_config(cfg: Config, path: str | os.PathLike) -> Path:
    """Write the resolved config (commented YAML, :func:`roughsense.config.describe`) atomically."""
    return atomic_write_text(path, describe(cfg))


__all__ = ["save_config"]
