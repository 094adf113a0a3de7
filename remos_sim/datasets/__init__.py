"""Data-set importers: ReMoCap, InterHuman, ExPI and plain joint arrays to folders of pair files.

Each format module turns a source folder into an :class:`~remos_sim.datasets.common.ImportPlan`
(``plan(src, config)``); :func:`~remos_sim.datasets.common.run_import` writes ``DIR/<split>/<clip>.npz``
and ``DIR/dataset.json`` (see ``docs/formats.md``). :func:`import_dataset` does both.
"""

from __future__ import annotations

import os
from typing import Any

from remos_sim.datasets import expi, interhuman, joints, remocap
from remos_sim.datasets.common import ClipData, ClipTask, ImportPlan, ImportSummary, SkipClip, run_import
from remos_sim.datasets.expi import ExpiConfig
from remos_sim.datasets.interhuman import InterHumanConfig
from remos_sim.datasets.joints import JointsConfig
from remos_sim.datasets.remocap import RemocapConfig
from remos_sim.datasets.split import SplitConfig, split_plan
from remos_sim.errors import InputError

# format name -> (plan function, configuration class)
FORMATS: dict[str, tuple[Any, type]] = {
    "remocap": (remocap.plan, RemocapConfig),
    "interhuman": (interhuman.plan, InterHumanConfig),
    "expi": (expi.plan, ExpiConfig),
    "joints": (joints.plan, JointsConfig),
}


def plan_import(format: str, src: str | os.PathLike, config: Any = None) -> ImportPlan:
    """The plan of importing `src` as `format` (default configuration where `config` is None)."""
    if format not in FORMATS:
        raise InputError(f"unknown data-set format {format!r}; known: {', '.join(FORMATS)}")
    fn, cls = FORMATS[format]
    if config is not None and not isinstance(config, cls):
        raise TypeError(f"format {format!r} takes a {cls.__name__}, got {type(config).__name__}")
    return fn(src, config if config is not None else cls())


def import_dataset(
    format: str, src: str | os.PathLike, out_dir: str | os.PathLike, config: Any = None, **kwargs: Any
) -> ImportSummary:
    """Imports a data set folder into ``out_dir`` (keyword arguments go to :func:`run_import`)."""
    return run_import(plan_import(format, src, config), out_dir, **kwargs)


__all__ = [
    "FORMATS",
    "ClipData",
    "ClipTask",
    "ExpiConfig",
    "ImportPlan",
    "ImportSummary",
    "InterHumanConfig",
    "JointsConfig",
    "RemocapConfig",
    "SkipClip",
    "SplitConfig",
    "import_dataset",
    "plan_import",
    "run_import",
    "split_plan",
]
