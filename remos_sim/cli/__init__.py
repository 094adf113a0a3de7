"""The ``remos-sim`` command line: parsing, progress and exit codes, nothing else.

Each verb is a module of this package that defines ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int | None`` (and ``NAME`` where the verb is not the module name). Verb modules
import heavy libraries (torch, mujoco, pxr) inside ``run``, so ``--help`` stays fast.

Exit codes (SPEC): 0 done; 2 bad input or arguments, as one ``error:`` line on stderr; 1 a bug.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from remos_sim import __version__
from remos_sim.errors import RemosError, did_you_mean


class _Formatter(argparse.HelpFormatter):
    """Help that shows every option's default (where its own text does not already say it)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if ("default" in text or d in (None, False, argparse.SUPPRESS) or not action.option_strings
                or isinstance(action, argparse._StoreConstAction | argparse._StoreTrueAction)):
            return text
        shown = " ".join(map(str, d)) if isinstance(d, list | tuple) else d
        return f"{text} (default {shown})".replace("%", "%%")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one ``error:`` line and exit code 2, and whose help shows
    every option's default."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"error: {self.prog}: {message} (see {self.prog} --help)\n")
        raise SystemExit(2)

    def parse_args(self, args=None, namespace=None):  # type: ignore[override]
        """As argparse's, but an unknown option is reported by the verb it was given to, with the
        closest option name of that verb."""
        ns, extra = self.parse_known_args(args, namespace)
        if extra:
            verb = _verb_parser(self, ns)
            opts = [o for a in verb._actions for o in a.option_strings]
            hint = did_you_mean(extra[0].split("=")[0], opts) if extra[0].startswith("-") else ""
            verb.error(f"unrecognized arguments: {' '.join(extra)}{hint}")
        return ns


def _verb_parser(parser: argparse.ArgumentParser, ns: argparse.Namespace) -> argparse.ArgumentParser:
    """The innermost (sub)parser that `ns` was parsed by (``remos-sim import joints``'s for example)."""
    while True:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        name = getattr(ns, sub.dest, None) if sub is not None else None
        if sub is None or name not in sub.choices:
            return parser
        parser = sub.choices[name]


def _verb_modules():
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if not info.name.startswith("_"):
            yield importlib.import_module(f"{__name__}.{info.name}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="remos-sim", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"remos-sim {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    sub.required = True
    for mod in _verb_modules():
        name = getattr(mod, "NAME", mod.__name__.rsplit(".", 1)[1].replace("_", "-"))
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP, formatter_class=_Formatter)
        mod.add_arguments(p)
        p.set_defaults(func=mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except RemosError as e:
        sys.stderr.write(f"error: {e}\n")
        return 2
    except OSError as e:  # unreadable input, unwritable output: the user's to fix, not a bug
        where = f"{e.filename}: " if e.filename else ""
        sys.stderr.write(f"error: {where}{e.strerror or e}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())
