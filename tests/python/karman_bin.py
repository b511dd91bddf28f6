"""The karman binary the Python tests run: $KARMAN_BIN, else target/release/karman."""

import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def karman_or_skip():
    """Absolute path of the binary. Without one the calling test module is skipped, unless
    $KARMAN_BIN asked for it explicitly (cargo xtask test): then it fails instead."""
    karman = os.environ.get("KARMAN_BIN") or str(ROOT / "target" / "release" / "karman")
    karman = os.path.abspath(shutil.which(karman) or karman)
    if not (os.path.isfile(karman) and os.access(karman, os.X_OK)):
        if os.environ.get("KARMAN_BIN"):
            raise RuntimeError(f"KARMAN_BIN={karman} is not an executable")
        pytest.skip(f"no karman binary at {karman} (cargo build --release, or set KARMAN_BIN)",
                    allow_module_level=True)
    return karman
