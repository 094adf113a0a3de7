"""The command line: verbs listed, errors as one line with exit code 2."""

import subprocess
import sys


def test_help_lists_the_verbs(cli):
    code, out, _ = cli("--help")
    assert code == 0 and "VERB" in out


def test_unknown_verb_is_one_error_line(cli):
    code, out, err = cli("no-such-verb")
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error:") and "Traceback" not in err


def test_console_entry_point_exit_code():
    p = subprocess.run([sys.executable, "-m", "remos_sim.cli", "--version"], capture_output=True, text=True)
    assert p.returncode == 0 and p.stdout.startswith("remos-sim ")


def test_python_api_exports_every_lazy_name():
    import remos_sim

    for name in remos_sim._LAZY:
        assert callable(getattr(remos_sim, name)) or isinstance(getattr(remos_sim, name), type), name


def test_the_command_lines_guidance_choices_are_the_librarys():
    """cli._common keeps its own copy (so that parsing imports no torch); it must not drift."""
    from remos_sim.cli._common import GUIDANCE_CHOICES as cli_choices
    from remos_sim.guidance import GUIDANCE_CHOICES

    assert cli_choices == GUIDANCE_CHOICES


def test_the_command_lines_window_modes_are_the_librarys():
    from remos_sim.cli._common import WINDOW_MODES as cli_modes
    from remos_sim.eval.evaluate import EvalConfig
    from remos_sim.sampling import WINDOW_MODES, SampleConfig

    assert cli_modes == WINDOW_MODES and SampleConfig().windows == EvalConfig().windows == WINDOW_MODES[0]
