"""Helpers the verbs share: common options and the progress bar."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def add_overwrite(p: argparse.ArgumentParser) -> None:
    p.add_argument("--overwrite", action="store_true", help="replace output files that already exist")


def add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_seed(p: argparse.ArgumentParser, default: int = 0) -> None:
    p.add_argument("--seed", type=int, default=default, help=f"random seed (default {default})")


def positive_int(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return v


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
