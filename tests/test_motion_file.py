"""The motion file: validation on load, atomic writes, keys kept, bad input through the CLI."""

import json

import numpy as np
import pytest

from remos_sim import InputError, OutputExistsError, PairClip, load_pair, save_pair
from remos_sim.motion.clip import clip_arrays
from remos_sim.skeleton import SMPLH22, SMPLH52


def _clip(N=6, skeleton=SMPLH52, reactor=True):
    rng = np.random.default_rng(0)
    a = rng.normal(size=(N, skeleton.num_joints, 3))
    return PairClip(actor=a, skeleton=skeleton, fps=20, body_only=False,
                    reactor=a + 1.0 if reactor else None, meta={"family": "test"})


def test_round_trip_keeps_every_key(tmp_path):
    c = _clip().replace(extras={"actor_qpos": np.arange(12.0).reshape(6, 2)}).with_record("unit", k=1)
    p = save_pair(c, tmp_path / "a.npz")
    d = load_pair(p)
    assert d.skeleton is SMPLH52 and d.fps == 20.0 and d.num_frames == 6
    np.testing.assert_array_equal(d.actor, c.actor)
    np.testing.assert_array_equal(d.reactor, c.reactor)
    assert d.extras["actor_qpos"].dtype == np.float64
    assert d.meta["family"] == "test" and d.meta["history"][-1]["verb"] == "unit"
    assert d.actor.dtype == np.float32


def test_existing_output_is_not_overwritten(tmp_path):
    p = save_pair(_clip(), tmp_path / "a.npz")
    before = p.read_bytes()
    with pytest.raises(OutputExistsError):
        save_pair(_clip(N=3), p)
    assert p.read_bytes() == before
    save_pair(_clip(N=3), p, overwrite=True)
    assert load_pair(p).num_frames == 3


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    import remos_sim.motion.clip as clip_mod

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(clip_mod.np, "savez_compressed", boom)
    with pytest.raises(RuntimeError):
        save_pair(_clip(), tmp_path / "a.npz")
    assert list(tmp_path.iterdir()) == []


def _write(tmp_path, **changes):
    arrays = clip_arrays(_clip())
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    p = tmp_path / "bad.npz"
    np.savez(p, **arrays)
    return p


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"actor": None}, "missing keys \\['actor'\\]"),
        ({"actor": np.zeros((6, 51, 3), np.float32)}, "actor must have shape \\(N, 52, 3\\), got \\(6, 51, 3\\)"),
        ({"reactor": np.zeros((5, 52, 3), np.float32)}, "reactor must have 6 frames"),
        ({"actor": np.full((6, 52, 3), np.nan, np.float32)}, "NaN or infinite values \\(first in frame 0\\)"),
        ({"fps": np.asarray(-1.0)}, "fps must be a positive number"),
        ({"skeleton": np.asarray(["a", "b"])}, "skeleton must be a scalar"),
        ({"joint_names": np.asarray(["x"] * 52)}, "joint 0 should be 'pelvis'|duplicate"),
        ({"parents": np.zeros(52, np.float32)}, "parents must be"),
        ({"meta_json": np.asarray("{")}, "meta_json is not valid JSON"),
        ({"actor": np.asarray([["a"]])}, "actor must hold floating-point joint positions"),
    ],
)
def test_malformed_files_say_what_was_expected(tmp_path, changes, message):
    with pytest.raises(InputError, match=message):
        load_pair(_write(tmp_path, **changes))


def test_not_an_npz(tmp_path):
    p = tmp_path / "x.npz"
    p.write_text("hello")
    with pytest.raises(InputError, match="not a readable .npz"):
        load_pair(p)
    with pytest.raises(InputError, match="no such file"):
        load_pair(tmp_path / "missing.npz")


def test_body_only_skeleton(tmp_path):
    c = _clip(skeleton=SMPLH22).replace(body_only=True)
    d = load_pair(save_pair(c, tmp_path / "b.npz"))
    assert d.skeleton is SMPLH22 and d.body_only and not d.skeleton.has_hands
    assert json.loads(str(np.load(tmp_path / "b.npz")["meta_json"]))["family"] == "test"


@pytest.mark.parametrize(
    "key, dtype",
    [("actor", np.int64), ("reactor", np.int32), ("actor", np.bool_), ("reactor_samples", np.uint8),
     ("actor_sim", np.int16)],
)
def test_non_float_joint_arrays_are_refused(tmp_path, key, dtype):
    c = _clip()
    values = {"actor": c.actor, "reactor": c.reactor, "reactor_samples": np.stack([c.reactor] * 2),
              "actor_sim": c.actor}
    p = _write(tmp_path, **{key: values[key].astype(dtype)})
    with pytest.raises(InputError, match=f"{key} must hold floating-point joint positions \\[m\\], got dtype "):
        load_pair(p)


@pytest.mark.parametrize("verb", ["track", "sample", "export", "render", "eval"])
def test_integer_actor_is_one_error_line_in_every_verb(tmp_path, cli, verb):
    """A pair file whose actor is int64 (metres truncated) was tracked without a word: 575.6 mm error."""
    arrays = clip_arrays(_clip(N=12, skeleton=SMPLH22))
    arrays["actor"] = np.round(arrays["actor"]).astype(np.int64)
    p = tmp_path / "int.npz"
    np.savez(p, **arrays)
    out = tmp_path / "out"
    argv = {"track": ("track", p, "-o", out / "sim.npz"),
            "sample": ("sample", "--actor", p, "-o", out / "s.npz", "--steps", "2"),
            "export": ("export", p, "-o", out / "scene.usda"),
            "render": ("render", p, "-o", out / "p.mp4"),
            "eval": ("eval", "--pairs", p, "-o", out / "r.json")}[verb]
    code, _, err = cli(*argv)
    assert code == 2, err
    assert err.startswith("error:") and err.count("\n") == 1 and "Traceback" not in err, err
    assert "actor must hold floating-point joint positions" in err and "int64" in err
    assert not out.exists()
