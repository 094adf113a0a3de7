"""The error family of remos_sim.

Every error a user can cause derives from :class:`RemosError`; the command line turns it into one
``error:`` line on stderr and exit code 2. Anything else that escapes is a bug (exit code 1).
Messages say what was expected and what was found.
"""


class RemosError(Exception):
    """Base class of all user-facing errors (bad input, bad arguments, unusable files)."""


class InputError(RemosError):
    """A file or array that is missing, malformed, of the wrong shape, or holds NaN or infinity."""


class SkeletonError(InputError):
    """A skeleton that is unknown, inconsistent, or does not match what is expected."""


class OutputExistsError(RemosError):
    """An output file already exists and ``overwrite`` was not asked for."""


class CheckpointError(RemosError):
    """A checkpoint that is missing, corrupt, or does not fit the data."""


class SimulationError(RemosError):
    """A simulation that cannot be set up or run (an unstable run is reported, not raised)."""


def did_you_mean(name: str, choices) -> str:
    """`` (did you mean 'x'?)`` where `name` is close to one of `choices` (difflib), else ``""``:
    for error messages about a misspelt name."""
    import difflib

    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=3, cutoff=0.6)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"
