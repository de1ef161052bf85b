"""Shared fixtures and skip markers."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

TESTS_DATA_DIR = Path(__file__).parent / "data"


def radiance_bin_dir() -> Path | None:
    """Folder of the Radiance binaries shipped by pyradiance, or None."""
    try:
        import pyradiance
    except ImportError:
        return None
    folder = Path(pyradiance.__file__).parent / "bin"
    return folder if (folder / "evalglare").exists() else None


def radiance_env() -> dict[str, str]:
    """Environment to run pyradiance's binaries directly (PATH and RAYPATH)."""
    folder = radiance_bin_dir()
    if folder is None:
        raise RuntimeError("pyradiance binaries not available")
    env = dict(os.environ)
    env["PATH"] = f"{folder}{os.pathsep}{env.get('PATH', '')}"
    lib = folder.parent / "lib"
    env["RAYPATH"] = f".{os.pathsep}{lib}"
    return env


requires_radiance = pytest.mark.skipif(
    radiance_bin_dir() is None, reason="pyradiance (Radiance binaries) not installed"
)


def radiance_tool(name: str) -> str:
    folder = radiance_bin_dir()
    path = (folder / name) if folder else None
    if path is None or not path.exists():
        found = shutil.which(name)
        if found is None:
            raise RuntimeError(f"Radiance tool {name} not found")
        return found
    return str(path)


#: The embedded default site of ``ndfield demo``.
DEMO_SITE = Path(__file__).resolve().parents[1] / "ndfield" / "data" / "demo_site.toml"
