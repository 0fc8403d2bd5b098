"""Where the external engines and networks live: ``$XDG_CACHE_HOME/videoworld/engines`` (default
``~/.cache/videoworld/engines``), never the working directory."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "videoworld" / "engines"
