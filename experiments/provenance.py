"""Where a result came from: package versions and the git revision, for manifests."""

from __future__ import annotations

import importlib.metadata
import subprocess
from pathlib import Path

PACKAGES = (
    "occbench",
    "numpy",
    "scipy",
    "torch",
    "pybullet",
    "trimesh",
    "libsumo",
    "highway-env",
    "rerun-sdk",
    "pyarrow",
    "embreex",
    "fpsample",
    "open3d",
)


def package_versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """Installed version of each package, or "not installed"."""
    out = {}
    for package in packages:
        try:
            out[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            out[package] = "not installed"
    return out


def git_revision(folder: Path | None = None) -> str:
    """The commit of the git checkout at `folder` (default: the working directory, where the
    README's commands run), with "+dirty" for local changes; "unknown" outside a checkout."""
    where = folder or Path.cwd()
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + ("+dirty" if dirty else "")
