"""One command-line grammar: a flag means one thing in every verb, every option says its default,
every verb takes -q/--quiet, and mistakes get one error line that says what to do."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from remos_sim.cli import build_parser

# What each shared flag means, as the words its help must contain in every verb that has it.
MEANING = {
    "--threads": "torch",
    "--workers": "processes",
    "--seed": "random seed",
    "--quiet": "no progress bar",
    "--overwrite": "replace",
    "--device": "device",
}
# Verbs that draw random numbers, so take --seed (SPEC: every verb that samples).
DRAWS = {"sample", "eval", "synth", "synth-preview", "train", "demo", "run", "import interhuman"}


def _verbs() -> dict[str, argparse.ArgumentParser]:
    """{"sample": parser, "import joints": parser, ...}: every leaf verb's parser."""
    out = {}

    def walk(prefix: str, p: argparse.ArgumentParser) -> None:
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            out[prefix] = p
            return
        for name, sp in subs[0].choices.items():
            walk(f"{prefix} {name}".strip(), sp)

    walk("", build_parser())
    return out


VERBS = _verbs()


def _options(p: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in p._actions if a.option_strings and not isinstance(a, argparse._HelpAction)]


@pytest.mark.parametrize("verb", sorted(VERBS))
def test_every_verb_has_quiet_and_help_with_defaults(verb):
    p = VERBS[verb]
    text = p.format_help()
    assert "-q, --quiet" in text, verb
    for a in _options(p):
        assert a.help, f"{verb} {a.option_strings} has no help text"
        if a.default not in (None, False) and not isinstance(a, argparse._StoreTrueAction):
            assert "default" in p._get_formatter()._get_help_string(a), f"{verb} {a.option_strings}: no default"
    if verb in DRAWS:
        assert "--seed" in text, verb


def test_a_flag_means_one_thing_across_verbs():
    seen: dict[str, set[str]] = {}
    for verb, p in VERBS.items():
        for a in _options(p):
            for flag in a.option_strings:
                if flag in MEANING:
                    assert MEANING[flag] in a.help, f"{verb} {flag}: {a.help!r} does not mean {MEANING[flag]!r}"
                if flag == "--samples":  # a count everywhere (track's switch is --all-samples)
                    assert a.type is not None and a.nargs is None and not isinstance(a, argparse._StoreTrueAction), verb
                seen.setdefault(flag, set()).add(a.dest)
    for flag, dests in seen.items():  # one flag, one destination: no verb reuses a name for something else
        assert len(dests) == 1 or flag in ("-o",), (flag, dests)
    assert "--threads" not in [f for a in _options(VERBS["track"]) for f in a.option_strings]


def test_one_default_for_ddim_steps():
    from remos_sim.scene import SampleSpec

    steps = {v: a.default for v, p in VERBS.items() for a in _options(p) if "--steps" in a.option_strings}
    assert set(steps.values()) == {SampleSpec().steps}, steps


def _one_error_line(code, err, *words):
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err


def test_missing_gpu_is_one_error_line_before_any_work(cli, tmp_path):
    import torch

    dev = "cuda" if not torch.cuda.is_available() else f"cuda:{torch.cuda.device_count()}"
    for argv in (("sample", "--actor", tmp_path / "missing.npz", "-o", tmp_path / "o.npz", "--device", dev),
                 ("train", "--data", tmp_path, "-o", tmp_path / "run", "--device", dev)):
        code, _, err = cli(*argv)
        _one_error_line(code, err, f"remos-sim {argv[0]}", "--device")  # the device, not the missing file
    code, _, err = cli("sample", "--actor", "a.npz", "-o", tmp_path / "o.npz", "--device", "gpu")
    _one_error_line(code, err, "did you mean 'cuda'")
    assert not list(tmp_path.iterdir())


def test_unknown_option_names_the_verb_and_the_closest_flag(cli):
    code, _, err = cli("track", "x.npz", "-o", "y.npz", "--sampels")
    _one_error_line(code, err, "remos-sim track:", "--sampels", "did you mean '--all-samples'")
    code, _, err = cli("import", "joints", "x", "-o", "y", "--unit", "cm", "--bogus")
    _one_error_line(code, err, "remos-sim import joints:", "--bogus")


def test_errors_say_what_to_do(cli, tmp_path):
    bvh = tmp_path / "walk.bvh"
    bvh.write_text("HIERARCHY\nROOT Hips\n{\n}\n")
    code, _, err = cli("track", bvh, "-o", tmp_path / "s.npz")
    _one_error_line(code, err, "BVH", "remos-sim convert")
    foreign = tmp_path / "poses.npz"
    np.savez(foreign, positions=np.zeros((4, 22, 3)))
    code, _, err = cli("sample", "--actor", foreign, "-o", tmp_path / "o.npz")
    _one_error_line(code, err, "remos-sim import joints")
    code, _, err = cli("sample", "--actor", tmp_path, "-o", tmp_path / "o.npz")
    _one_error_line(code, err, "is a folder")
    code, _, err = cli("run", "danse", "-o", tmp_path / "run")
    _one_error_line(code, err, "did you mean 'dance'")
    code, _, err = cli("track", tmp_path, "-o", tmp_path / "out.npz")
    _one_error_line(code, err, "is a folder", "give a folder")
    assert not (tmp_path / "out.npz").exists() and not (tmp_path / "run").exists()


def test_misspelt_joint_gets_did_you_mean():
    from remos_sim.errors import SkeletonError
    from remos_sim.skeleton import SMPLH52

    with pytest.raises(SkeletonError, match="did you mean 'right_wrist'"):
        SMPLH52.index("right_wirst")


def test_height_check_rejects_a_2_5_cm_person():
    from remos_sim.errors import InputError
    from remos_sim.motion.units import check_height

    check_height(170.0, "cm")  # 1.7 m: fine
    # A CMU file's person (25 file units of 1/0.45 inch: 1.41 m) read as millimetres stands 2.5 cm tall.
    with pytest.raises(InputError, match=r"stands 0\.025 m tall \(25 file units\).*try --units cmu"):
        check_height(25.0, "mm")
    with pytest.raises(InputError, match="outside 1.0-2.3 m"):
        check_height(2.5, "m")


def test_convert_refuses_wrong_units_with_the_height_found(cli, cmu_pair, tmp_path):
    code, _, err = cli("convert", cmu_pair[0], "-o", tmp_path / "a.npz", "--units", "mm")
    _one_error_line(code, err, "m tall", "try --units cmu")
    assert not (tmp_path / "a.npz").exists()


def test_scenes_by_name():
    from remos_sim.scene import find_scene, load_scene, scene_names

    assert {"dance", "handshake"} <= set(scene_names())
    assert load_scene(find_scene("dance")).name == "dance"
