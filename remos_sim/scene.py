"""Scene files (TOML): which actor, which checkpoint and sampler, guidance, simulation and export.

A scene is a frozen :class:`Scene` of one frozen dataclass per table. Loading checks every key
against the dataclass fields: an unknown key, a wrong type or a missing file is an
:class:`~remos_sim.errors.InputError` naming the file, the table and the key.

Example (``scenes/handshake.toml``)::

    [actor]
    family = "handshake"   # a synthetic clip: family and seed; or file = "pair.npz" / "actor.bvh"
    seed = 2000003

    [sample]
    samples = 3
    sampler = "ddim"
    steps = 20
"""

from __future__ import annotations

import dataclasses
import os
import re
import tomllib
import types
import typing
from pathlib import Path
from typing import Any

from remos_sim.errors import InputError, did_you_mean
from remos_sim.motion.units import UNIT_CHOICES, UP_AXES
from remos_sim.resources import shipped_path


@dataclasses.dataclass(frozen=True, kw_only=True)
class ActorSpec:
    """Where the actor comes from: a synthetic family and seed, or a file (pair .npz or .bvh).

    Attributes:
      family: synthetic interaction family (``remos-sim synth --help`` lists them).
      seed: generator seed of the synthetic clip (test-split seeds start at 2,000,000).
      seconds: clip length [s] of a synthetic clip.
      setup: the synthetic staging (``SynthConfig.setup``): ``v4`` (the default: the generator of the
        shipped model's training data, both persons in place) or ``real`` (both walk in from 1-4 m apart,
        interact and part; the data the next model trains on).
      file: a pair file or BVH file, relative to the scene file; overrides `family`. ``${NAME}`` in it is
        the environment variable NAME (``file = "${REMOS_CMU_DIR}/18_01.bvh"``): data that a scene
        names but the repository does not hold.
      fps: frame rate [1/s] the actor is brought to.

    A BVH file is converted by :func:`remos_sim.motion.convert.convert_bvh` with these keys (the
    ``convert`` verb's options; other actors refuse them):
      skeleton: ``cmu`` (a CMU BVH mapped onto smplh52's 22 body joints, the shipped model's) or
        ``source`` (the file's own joints; sampling then needs a checkpoint trained on them).
      units: the file's length unit (``auto``, ``m``, ``cm``, ``mm``, ``inch``, ``cmu``).
      up: the file's up axis, ``y`` or ``z``.
      first_frame: the file's first frame (0-based) to use; omitted: frame 0, or 1 where frame 0 is a
        conversion T-pose.
      end_frame: the file's frame the clip ends before; omitted: the last frame.
    """

    family: str = "handshake"
    seed: int = 2_000_000
    seconds: float = 4.0
    setup: str = "v4"
    file: str = ""
    fps: float = 20.0
    skeleton: str = "cmu"
    units: str = "auto"
    up: str = "y"
    first_frame: int | None = None
    end_frame: int | None = None

    def convert_config(self) -> Any:
        """The :class:`~remos_sim.motion.convert.ConvertConfig` a BVH actor file is converted with."""
        from remos_sim.motion.convert import ConvertConfig

        return ConvertConfig(fps=self.fps, units=self.units, up=self.up,
                             skeleton="smplh52" if self.skeleton == "cmu" else self.skeleton,
                             skip_frames="auto" if self.first_frame is None else self.first_frame,
                             end_frame=self.end_frame)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SampleSpec:
    """Sampling the reaction: checkpoint (empty: the shipped one), sampler, steps, samples, guidance, and
    where contact guidance's touch plan comes from (`touch`: predicted, planned or none; see
    :func:`remos_sim.sampling.touch_plan`) and the placement guidance's plan (`placement`: predicted, real or
    none; see :func:`remos_sim.sampling.placement_plan`)."""

    checkpoint: str = ""
    sampler: str = "ddim"
    steps: int = 20
    samples: int = 3
    seed: int = 0
    guidance: str = "spatial"
    gamma: float = 1e-3
    touch: str = "predicted"
    placement: str = "predicted"


@dataclasses.dataclass(frozen=True, kw_only=True)
class GuidedSpec:
    """The physics-guided resample (contact feedback); `enabled = false` skips the stage."""

    enabled: bool = True
    guidance: str = "all"
    steps: int = 20


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrackSpec:
    """Tracking both persons in MuJoCo: residual pelvis wrench on or off."""

    residual: bool = True


@dataclasses.dataclass(frozen=True, kw_only=True)
class ExportSpec:
    """What the run writes for review: USD format, preview video, report."""

    usd: str = "usda"
    render: bool = True
    report: bool = True


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scene:
    """A whole scene; `source` is the file it came from (relative paths resolve against its folder)."""

    name: str = "scene"
    description: str = ""
    actor: ActorSpec = ActorSpec()
    sample: SampleSpec = SampleSpec()
    guided: GuidedSpec = GuidedSpec()
    track: TrackSpec = TrackSpec()
    export: ExportSpec = ExportSpec()
    source: str = ""

    def resolve(self, path: str) -> Path:
        """`path` with its ``${NAME}`` environment variables put in, relative to the scene file's folder
        (absolute paths unchanged). A path that starts with a variable whose value is a relative folder is
        taken from the current directory (``REMOS_CMU_DIR=data/cmu`` set in the shell means ./data/cmu).

        Raises:
          InputError: `path` names an environment variable that is not set.
        """
        unset = _unset_variables(path)
        if unset:
            raise InputError(f"{self.source or 'scene'}: {path!r} names the environment variable {unset[0]}, which "
                             f"is not set: export {unset[0]}=DIR, the folder that holds {Path(path).name} (see the "
                             f"scene file's comment)")
        head, rest = "", path
        if lead := _VARIABLE.match(path):  # a folder set in the shell: a relative one is the current directory's
            head, rest = str(Path(os.environ[lead.group(1)]).expanduser().absolute()), path[lead.end():]
        p = Path(head + _VARIABLE.sub(lambda m: os.environ[m.group(1)], rest)).expanduser()
        return p if p.is_absolute() or not self.source else Path(self.source).parent / p


_VARIABLE = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)\}")


def _unset_variables(path: str) -> list[str]:
    """The ``${NAME}`` variables of `path` that the environment does not set (or sets to nothing)."""
    return [m.group(1) for m in _VARIABLE.finditer(path) if not os.environ.get(m.group(1))]


_CHOICES = {
    ("actor", "skeleton"): ("cmu", "source"),
    ("actor", "units"): UNIT_CHOICES,
    ("actor", "up"): UP_AXES,
    ("actor", "setup"): ("v4", "real"),
    ("sample", "sampler"): ("ddpm", "ddim"),
    ("sample", "guidance"): ("none", "spatial", "contact", "all"),
    ("guided", "guidance"): ("contact", "all"),
    ("sample", "touch"): ("predicted", "planned", "none"),
    ("sample", "placement"): ("predicted", "real", "none"),
    ("export", "usd"): ("usda", "usdc"),
}


def _check_type(where: str, value: Any, hint: Any) -> Any:
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if hint in (int, float, str, bool) and (type(value) is not hint):
        raise InputError(f"{where} must be {hint.__name__}, got {type(value).__name__} {value!r}")
    return value


def _build(cls: type, table: Any, where: str, path: str) -> Any:
    if not isinstance(table, dict):
        raise InputError(f"{path}: {where} must be a table, got {type(table).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls) if f.name != "source"}
    unknown = sorted(set(table) - fields)
    if unknown:
        raise InputError(f"{path}: unknown key {where}.{unknown[0]}; known keys: {', '.join(sorted(fields))}")
    kwargs = {}
    for key, value in table.items():
        hint = hints[key]
        if dataclasses.is_dataclass(hint):
            kwargs[key] = _build(hint, value, f"[{key}]", path)
            continue
        if isinstance(hint, types.UnionType):
            hint = next(h for h in typing.get_args(hint) if h is not type(None))
        kwargs[key] = _check_type(f"{path}: {where}.{key}", value, hint)
        section = where.strip("[]")
        choices = _CHOICES.get((section, key))
        if choices and kwargs[key] not in choices:
            raise InputError(f"{path}: {where}.{key} must be one of {', '.join(choices)}, got {value!r}")
    return cls(**kwargs)


_BVH_KEYS = ("skeleton", "units", "up", "first_frame", "end_frame")


def _check_bvh_keys(scene: Scene, table: dict, path: str) -> None:
    """The BVH keys of [actor]: only with a .bvh file, and a frame range that holds frames."""
    a = scene.actor
    given = [k for k in _BVH_KEYS if k in table]
    if given and not a.file.lower().endswith(".bvh"):
        raise InputError(f"{path}: actor.{given[0]} applies to a BVH actor (actor.file = \"....bvh\") only")
    if a.first_frame is not None and a.first_frame < 0:
        raise InputError(f"{path}: actor.first_frame must be >= 0, got {a.first_frame}")
    if a.end_frame is not None and a.end_frame <= (a.first_frame or 0):
        raise InputError(f"{path}: actor.end_frame must be above actor.first_frame ({a.first_frame or 0}), "
                         f"got {a.end_frame}")


def scene_names() -> list[str]:
    """The names of the scenes that ship with the package (``remos-sim run NAME``)."""
    d = shipped_path("scenes")
    return sorted(p.stem for p in d.glob("*.toml")) if d.is_dir() else []


def find_scene(name_or_path: str | os.PathLike) -> Path:
    """A scene file: `name_or_path` itself where it is a file, else the shipped scene of that name.

    Raises:
      InputError: neither a file nor a shipped scene (the message lists the names, the closest first).
    """
    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.suffix.lower() in ("", ".toml") and len(p.parts) <= 2:  # `dance`, `dance.toml`, `scenes/dance.toml`
        shipped = shipped_path("scenes", f"{p.stem}.toml")
        if shipped.is_file():
            return shipped
    names = scene_names()
    raise InputError(f"{p}: no such scene file, nor a shipped scene of that name{did_you_mean(p.stem, names)}; "
                     f"shipped scenes: {', '.join(names) or 'none'}")


def load_scene(path: str | os.PathLike) -> Scene:
    """Reads and validates a scene file.

    Raises:
      InputError: unreadable TOML, unknown key, wrong type, bad choice, or a named file that is missing.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such scene file")
    try:
        table = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: not valid TOML ({e})") from None
    table.setdefault("name", path.stem)
    scene = dataclasses.replace(_build(Scene, table, "scene", str(path)), source=str(path))
    # a file behind an unset variable is checked when the scene runs (check_inputs): a scene whose data
    # this machine lacks still loads
    _check_files(scene, skip_unset=True)
    for label, value in (("actor.seconds", scene.actor.seconds), ("actor.fps", scene.actor.fps)):
        if value <= 0:
            raise InputError(f"{path}: {label} must be positive, got {value}")
    _check_bvh_keys(scene, table.get("actor", {}), str(path))
    for label, value in (("sample.steps", scene.sample.steps), ("sample.samples", scene.sample.samples),
                         ("guided.steps", scene.guided.steps)):  # fmt: skip
        if value < 1:
            raise InputError(f"{path}: {label} must be >= 1, got {value}")
    return scene


def check_inputs(scene: Scene) -> None:
    """Checks that the files `scene` names are there (before a run writes anything).

    Raises:
      InputError: a file behind an unset environment variable, or a file that does not exist.
    """
    _check_files(scene, skip_unset=False)


def _check_files(scene: Scene, *, skip_unset: bool) -> None:
    for label, file in (("actor.file", scene.actor.file), ("sample.checkpoint", scene.sample.checkpoint)):
        if not file or (skip_unset and _unset_variables(file)):
            continue
        p = scene.resolve(file)
        if not p.exists():
            shown = f"{file!r} ({p})" if _VARIABLE.search(file) else repr(file)
            raise InputError(f"{scene.source}: {label} names {shown}, which does not exist")
