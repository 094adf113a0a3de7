"""What made a result: the checkpoint's name and content hash, and the versions of the packages used.

Recorded by ``remos-sim sample`` and the pipeline in the ``sample`` record of ``meta_json`` and shown by
the report, so that two runs can be told apart (or found to be the same) without their folders.
"""

from __future__ import annotations

import hashlib
import os
from importlib import metadata
from pathlib import Path

# The packages whose versions change what a run computes (distribution names).
PACKAGES = ("remos-sim", "numpy", "torch", "mujoco", "warp-lang", "usd-core", "scipy")


def package_versions() -> dict[str, str]:
    """{distribution: version} of :data:`PACKAGES` that are installed."""
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def checkpoint_digest(path: str | os.PathLike) -> str:
    """SHA-256 (hex, first 16 digits) of a checkpoint's weights and configuration.

    `path` is a model directory (its ``*.safetensors`` and ``*.json`` files, in name order, names
    included) or one file. The model card and other text files are left out, so editing them keeps
    the digest.
    """
    path = Path(path)
    files = [path] if path.is_file() else sorted(p for p in path.iterdir()
                                                 if p.is_file() and p.suffix in (".safetensors", ".json"))
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode() + b"\0")
        with open(f, "rb") as fh:
            for block in iter(lambda fh=fh: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()[:16]
