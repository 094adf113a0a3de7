"""The files the package ships beside its code: the model folders of ``models/``, the MJCF of ``mjcf/`` and
the scene files of ``scenes/`` (``remos-sim run NAME``).

In the repository both are top-level folders. A wheel installs them as package data inside the package
(``remos_sim/models``, ``remos_sim/mjcf``, ``remos_sim/scenes``: ``setup.py`` maps the folders onto those names).
:func:`shipped_path` finds them through :mod:`importlib.resources`: inside the installed package first,
else in the repository beside the package (a source tree on ``PYTHONPATH`` or an editable install).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

SHIPPED_FOLDERS = ("models", "mjcf", "scenes")
_REPOSITORY = Path(__file__).resolve().parents[1]  # the source tree (or site-packages, installed)


def shipped_path(folder: str, *parts: str) -> Path:
    """The path of a shipped file or folder, e.g. ``shipped_path("models", "remos-synth")``.

    Args:
      folder: ``models``, ``mjcf`` or ``scenes``.
      parts: the path inside that folder (none: the folder itself).

    Returns the path where it exists; where neither place holds `folder`, the path inside the package
    (a wheel built without its data), so that the caller's "missing" message names where it was sought.
    """
    if folder not in SHIPPED_FOLDERS:
        raise ValueError(f"folder must be one of {', '.join(SHIPPED_FOLDERS)}, got {folder!r}")
    package = Path(str(resources.files("remos_sim")))
    for base in (package, package.parent):
        if (base / folder).is_dir():
            return base.joinpath(folder, *parts)
    return package.joinpath(folder, *parts)


def portable_paths(value: Any) -> Any:
    """`value` (JSON-like) with every absolute path replaced: relative to the repository where it lies
    inside it (``models/remos-synth``), else its file name; the metadata then names no machine folder."""
    if isinstance(value, dict):
        return {k: portable_paths(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [portable_paths(v) for v in value]
    if isinstance(value, str) and value.startswith(("/", "~")) or (isinstance(value, str) and len(value) > 2
                                                                   and value[1:3] in (":\\", ":/")):
        p = Path(value).expanduser()
        try:
            return p.resolve().relative_to(_REPOSITORY).as_posix()
        except (ValueError, OSError):
            return p.name
    return value
