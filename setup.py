"""Package layout that pyproject.toml cannot state: the top-level folders models/, mjcf/ and scenes/ travel in
the wheel as package data inside remos_sim (remos_sim/models, remos_sim/mjcf, remos_sim/scenes; see
remos_sim/resources.py).
Everything else (metadata, dependencies, entry points) is in pyproject.toml."""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["remos_sim", "remos_sim.*"]) + ["remos_sim.models", "remos_sim.mjcf",
                                                                        "remos_sim.scenes"],
    package_dir={"remos_sim.models": "models", "remos_sim.mjcf": "mjcf", "remos_sim.scenes": "scenes"},
    package_data={
        "remos_sim": ["py.typed"],
        "remos_sim.models": ["*/*.json", "*/*.safetensors", "*/*.md"],
        "remos_sim.mjcf": ["*.xml"],
        "remos_sim.scenes": ["*.toml"],
    },
    include_package_data=False,
)
