"""Helpers the verbs share: common options and the progress bar."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def add_overwrite(p: argparse.ArgumentParser) -> None:
    p.add_argument("--overwrite", action="store_true", help="replace output files that already exist")


def add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary lines")


_DEVICE_KINDS = ("cpu", "cuda", "mps")


def device(text: str) -> str:
    """An argparse type: a torch / Warp device (``cpu``, ``cuda``, ``cuda:N``, ``mps``) that this machine has,
    checked when the arguments are parsed, before any work."""
    kind, _, index = text.partition(":")
    if kind not in _DEVICE_KINDS or (index and not index.isdigit()) or (index and kind != "cuda"):
        from remos_sim.errors import did_you_mean

        hint = " (did you mean 'cuda'?)" if kind in ("gpu", "nvidia") else did_you_mean(kind, _DEVICE_KINDS)
        raise argparse.ArgumentTypeError(f"unknown device {text!r}{hint}; expected cpu, cuda, cuda:N or mps")
    if kind == "cpu":
        return text
    try:
        import torch
    except ImportError:
        raise argparse.ArgumentTypeError(f"device {text!r} needs torch, which is not installed; use cpu") from None
    if kind == "mps":
        if not torch.backends.mps.is_available():
            raise argparse.ArgumentTypeError("device 'mps' is not available on this machine; use cpu")
        return text
    n = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if n == 0:
        raise argparse.ArgumentTypeError(f"device {text!r}: this machine has no CUDA GPU that torch can use; "
                                         "use cpu (leave --device out)")
    if index and int(index) >= n:
        raise argparse.ArgumentTypeError(f"device {text!r}: this machine has {n} CUDA GPU(s), cuda:0 to "
                                         f"cuda:{n - 1}")
    return text


def add_seed(p: argparse.ArgumentParser, default: int = 0) -> None:
    p.add_argument("--seed", type=int, default=default,
                   help=f"random seed; the same seed gives the same output (default {default})")


def model_dir(text: str) -> str:
    """An argparse type: a checkpoint or feature-extractor folder; ``models/NAME`` names a shipped model from
    any working directory (where no such folder is here, the shipped one is used)."""
    p = Path(text)
    if not p.exists() and len(p.parts) >= 2 and p.parts[0] == "models":
        from remos_sim.resources import shipped_path

        shipped = shipped_path("models", *p.parts[1:])
        if shipped.exists():
            return str(shipped)
    return text


def positive_int(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return v


def nonneg_float(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not 0 <= v < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return v


def _weights(text: str) -> dict[str, float]:
    """``name=value,...`` contact guidance term weights (names checked by the config)."""
    out = {}
    for item in (i.strip() for i in text.split(",") if i.strip()):
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep:
            raise argparse.ArgumentTypeError(f"expected name=value pairs (penetration=0.5), got {item!r}")
    return out


def _steps(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated denoising steps, got {text!r}") from None


GUIDANCE_HELP = ("Eq. 11 guidance: the paper's spatial guidance at every step, contact feedback from MuJoCo at "
                 "late steps, all (both) or none")


DDIM_STEPS = 20  # the default of every verb and of scene files (remos_sim.scene.SampleSpec.steps)

GUIDANCE_CHOICES = ("none", "spatial", "contact", "all")  # remos_sim.guidance's (not imported here: no torch)
TOUCH_SOURCES = ("predicted", "planned", "none")  # remos_sim.sampling's
PLACEMENT_SOURCES = ("predicted", "real", "none")  # remos_sim.sampling's
PLACEMENT_GAMMA = 0.3  # remos_sim.guidance.placement's (tests hold them equal)
# ContactGuidanceConfig's defaults, for the help texts without importing torch (tests hold them equal)
CONTACT_DEFAULTS = {
    "gamma": 1.0, "start_t": 150, "seek_start_t": 300, "sim_at": (120, 60), "smooth": 8.0,
    "weights": {"penetration": 0.8, "hand_pull": 0.05, "hand_push": 0.2, "ground": 0.5, "floating": 0.1,
                "skating": 1.0, "projection": 0.3, "bones": 0.3, "finger_penetration": 0.5, "seek": 0.5,
                "finger_seek": 0.22},
}  # fmt: skip
WINDOW_MODES = ("fuse", "chain")  # remos_sim.sampling's, the first its default (not imported here: no torch)


def add_guidance_arguments(p: argparse.ArgumentParser, *, several: bool = False) -> None:
    """``--guidance`` (one choice, or with `several` one or more), ``--touch``, and the options of the
    terms; the contact defaults are those of ``ContactGuidanceConfig`` (:data:`CONTACT_DEFAULTS`)."""
    d = CONTACT_DEFAULTS
    if several:
        p.add_argument("--guidance", choices=GUIDANCE_CHOICES, nargs="+", default=["all"],
                       help=GUIDANCE_HELP + "; several: one row each (default all; the paper's: spatial)")
    else:
        p.add_argument("--guidance", choices=GUIDANCE_CHOICES, default="all",
                       help=GUIDANCE_HELP + " (default all; the paper's: spatial)")
    p.add_argument("--touch", choices=TOUCH_SOURCES, default="predicted",
                   help="where contact guidance's touch plan comes from: the shipped touch predictor on the actor "
                        "(predicted), the input's planned contacts (planned: synthetic clips), or none (the hand "
                        "pull follows the estimate's own Eq. 4 mask) (default predicted)")
    p.add_argument("--placement", choices=PLACEMENT_SOURCES, default="predicted",
                   help="placement guidance, added to any --guidance: keep the reactor where the shipped placement "
                        "predictor, reading seconds of the actor, says it stands (predicted); where the input's own "
                        "reactor stands (real: an oracle for benchmarks); or off (none) (default predicted)")
    p.add_argument("--placement-gamma", type=nonneg_float, default=PLACEMENT_GAMMA,
                   help="placement guidance scale: the share of the root's distance past the predicted spread "
                        f"closed per denoising step (default {PLACEMENT_GAMMA:g})")
    p.add_argument("--gamma", type=nonneg_float, default=1e-3, help="spatial guidance scale (default 1e-3)")
    p.add_argument("--contact-gamma", type=nonneg_float, default=d["gamma"],
                   help=f"contact guidance scale; the term weights are relative to it (default {d['gamma']:g})")
    p.add_argument("--contact-start", type=int, default=d["start_t"], metavar="T",
                   help=f"contact guidance acts at denoising steps t <= T of T=500; contact seeking from "
                        f"t <= {d['seek_start_t']} (default {d['start_t']})")
    p.add_argument("--contact-sim-at", type=_steps, default=d["sim_at"], metavar="T1,T2",
                   help="track the estimate in MuJoCo at the first step t <= each of these; DDIM 10: t = 111 "
                        f"and 55 (default {','.join(map(str, d['sim_at']))})")
    p.add_argument("--contact-no-sim", action="store_true",
                   help="contact guidance from the body capsules only, no simulation (cheaper)")
    p.add_argument("--contact-weights", type=_weights, default={}, metavar="NAME=W,...",
                   help="term weights, default " + ", ".join(f"{k}={v:g}" for k, v in d["weights"].items()))
    p.add_argument("--contact-smooth", type=nonneg_float, default=d["smooth"], metavar="LAMBDA",
                   help="temporal smoothing of each contact guidance step, lambda in frames^2 (the step spreads "
                        f"over about sqrt(lambda) frames; 0: the plain gradient; default {d['smooth']:g})")


def contact_config(args: argparse.Namespace, mask_threshold: float):
    """The ContactGuidanceConfig of the ``--contact-*`` options (see :func:`add_guidance_arguments`)."""
    from remos_sim.guidance.contact import ContactGuidanceConfig

    return ContactGuidanceConfig.from_weights(
        args.contact_weights, gamma=args.contact_gamma, start_t=args.contact_start, sim_at=args.contact_sim_at,
        simulate=not args.contact_no_sim, smooth=args.contact_smooth, mask_threshold=mask_threshold)


def progress(items: Iterable[T], *, quiet: bool = False, total: int | None = None, desc: str = "") -> Iterator[T]:
    """`items` with a progress bar on stderr, hidden with `quiet` or when stdout is not a terminal."""
    if quiet or not sys.stdout.isatty():
        yield from items
        return
    from tqdm import tqdm

    yield from tqdm(items, total=total, desc=desc, leave=False, dynamic_ncols=True)


def args_record(args: argparse.Namespace) -> dict:
    """The parsed arguments as a JSON-safe dict, for the provenance in ``meta_json``."""
    return {k: (str(v) if not isinstance(v, int | float | bool | str | type(None)) else v)
            for k, v in vars(args).items() if k != "func"}
