"""A wheel install works on its own: the shipped model, the feature extractor and the MJCF are package data.

The wheel is built from a copy of the package's files (no build isolation: setuptools comes from the
dev extra, nothing is downloaded), installed with ``--no-deps`` into a fresh virtual environment whose
dependencies (torch and the rest) come from this environment through a ``.pth`` file, and run from a
folder outside the source tree without ``PYTHONPATH``: ``remos_sim`` must be imported from the wheel
and ``remos-sim sample`` without ``--checkpoint`` must find the shipped model there.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE_FILES = ("pyproject.toml", "setup.py", "README.md", "remos_sim", "models", "mjcf", "scenes")
SHIPPED = ("remos_sim/models/remos-synth/model.safetensors", "remos_sim/models/remos-synth/config.json",
           "remos_sim/models/features-synth/body.safetensors", "remos_sim/models/features-synth/hands.safetensors",
           "remos_sim/models/features-synth/config.json", "remos_sim/models/touch-synth/touch.safetensors",
           "remos_sim/models/touch-synth/config.json", "remos_sim/models/placement-synth/placement.safetensors",
           "remos_sim/models/placement-synth/config.json", "remos_sim/mjcf/humanoid_smplh52.xml",
           "remos_sim/mjcf/humanoid_smplh22.xml", "remos_sim/mjcf/pair_smplh52.xml", "remos_sim/py.typed",
           "remos_sim/scenes/dance.toml", "remos_sim/scenes/handshake.toml")


def _run(argv, cwd, env, timeout=600):
    r = subprocess.run([str(a) for a in argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{argv}: {r.stderr[-3000:]}"
    return r.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv python, venv bin folder, a clean environment, the wheel's path)."""
    try:
        import setuptools  # noqa: F401
    except ImportError:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but setuptools (the dev extra) is missing: the wheel cannot be built offline")
        pytest.skip("setuptools is not installed (pip install -e '.[dev]'): the wheel cannot be built offline")
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in PACKAGE_FILES:
        p = REPO / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
        else:
            shutil.copy2(p, src / name)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", src, "-w", tmp / "dist"],
         tmp, env)  # fmt: skip
    (wheel,) = (tmp / "dist").glob("remos_sim-*.whl")
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], tmp, env)
    py = venv / "bin" / "python"
    purelib = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], tmp, env).strip())
    # the dependencies from this environment: its site folders after the venv's own (nested .pth files, such
    # as an editable install's, are not read from folders a .pth adds)
    deps = [p for p in [*site.getsitepackages(), sysconfig.get_path("purelib")] if Path(p).is_dir()]
    (purelib / "remos_sim_test_deps.pth").write_text("".join(f"{p}\n" for p in dict.fromkeys(deps)))
    _run([sys.executable, "-m", "pip", "--python", py, "install", "-q", "--no-deps", "--no-index", wheel], tmp, env)
    return py, venv / "bin", env, wheel, purelib


@pytest.mark.slow
def test_wheel_holds_the_shipped_files_and_is_small(installed):
    _, _, _, wheel, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    assert set(SHIPPED) <= names, sorted(set(SHIPPED) - names)
    assert not any(n.startswith(("tests/", "bench/", "scenes/", "models/", "mjcf/")) for n in names)
    assert wheel.stat().st_size < 10e6  # measured 2.75 MB (three models, the MJCF, the code)


@pytest.mark.slow
def test_the_installed_package_finds_its_data_and_samples_without_checkpoint(installed, tmp_path):
    py, bin_dir, env, _, purelib = installed
    probe = ("import json, mujoco, remos_sim\n"
             "from remos_sim.nn.checkpoint import SHIPPED_CHECKPOINT\n"
             "from remos_sim.eval.features import default_extractor_dir, load_extractor\n"
             "from remos_sim.resources import shipped_path\n"
             "from remos_sim.nn.touch import default_touch_dir\n"
             "from remos_sim.scene import find_scene\n"
             "m = mujoco.MjModel.from_xml_path(str(shipped_path('mjcf', 'humanoid_smplh52.xml')))\n"
             "load_extractor(default_extractor_dir())\n"
             "print(json.dumps({'package': remos_sim.__file__, 'model': str(SHIPPED_CHECKPOINT),\n"
             "  'features': str(default_extractor_dir()), 'touch': str(default_touch_dir()),\n"
             "  'mjcf': str(shipped_path('mjcf')), 'scene': str(find_scene('dance')), 'nbody': m.nbody}))\n")
    found = json.loads(_run([py, "-c", probe], tmp_path, env).strip().splitlines()[-1])
    for key in ("package", "model", "features", "touch", "mjcf", "scene"):  # `remos-sim run dance` too
        assert Path(found[key]).is_relative_to(purelib / "remos_sim"), (key, found[key])  # not the source tree
    assert found["nbody"] > 20

    from remos_sim.motion.clip import save_pair
    from remos_sim.synth import SynthConfig, generate_clip

    clip = generate_clip("handshake", 2_000_001, SynthConfig(seconds=3.0, fps=20.0))  # a short synthetic actor
    save_pair(clip.replace(reactor=None), tmp_path / "actor.npz")
    _run([bin_dir / "remos-sim", "sample", "--actor", "actor.npz", "-o", "out.npz", "--steps", "2", "--quiet"],
         tmp_path, env)  # fmt: skip
    from remos_sim.motion.clip import load_pair

    out = load_pair(tmp_path / "out.npz")
    assert out.reactor is not None and out.reactor.shape == clip.actor.shape
    assert str(purelib / "remos_sim" / "models" / "remos-synth") in json.dumps(out.meta["history"])
