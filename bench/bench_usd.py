"""USD export against MuJoCo's own exporter (``mujoco.usd``) on the same tracked scene.

    python bench/bench_usd.py [SIM.npz] [--frames N] [--render]

Without a SIM.npz, a synthetic two-humanoid scene (``remos_sim.export.demo_scene``) of N frames is used.
Prints file size and wall time of each exporter and the ratios, side by side, from one run.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path


def _mujoco_usd(scene, out_dir: Path) -> dict[str, tuple[int, float]]:
    """{filetype: (size [B], seconds)}: the per-frame scene updates plus the save of that file type."""
    import mujoco
    from mujoco.usd.exporter import USDExporter

    t0 = time.perf_counter()
    exp = USDExporter(model=scene.model, output_directory="mjusd", output_directory_root=str(out_dir),
                      verbose=False)
    d = mujoco.MjData(scene.model)
    for q in scene.qpos:
        d.qpos[:] = q
        mujoco.mj_forward(scene.model, d)
        exp.update_scene(d)
    update = time.perf_counter() - t0
    out = {}
    for ft in ("usdc", "usda"):
        t1 = time.perf_counter()
        exp.save_scene(filetype=ft)
        f = max((out_dir / "mjusd" / "frames").glob(f"*.{ft}"), key=lambda x: x.stat().st_mtime)
        out[ft] = (f.stat().st_size, update + time.perf_counter() - t1)
    return out


def _ours(sim_path: Path, out: Path) -> float:
    from remos_sim.export.simdata import load_sim
    from remos_sim.export.usd import export_usd

    t0 = time.perf_counter()
    export_usd(load_sim(sim_path), out, overwrite=True)
    return time.perf_counter() - t0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sim", nargs="?", help="a SIM.npz from `remos-sim track` (default: synthetic scene)")
    p.add_argument("--frames", type=int, default=50, help="frames of the synthetic scene (50)")
    p.add_argument("--render", action="store_true", help="also time the preview render (EGL) per setting")
    args = p.parse_args()
    from remos_sim.export.demo_scene import write_demo_sim
    from remos_sim.export.simdata import load_sim

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sim = Path(args.sim) if args.sim else write_demo_sim(tmp / "SIM.npz", num_frames=args.frames)
        scene = load_sim(sim)
        print(f"scene: {sim if args.sim else 'synthetic demo'}: {scene.num_frames} frames, {scene.model.ngeom} geoms,"
              f" {len(scene.contacts)} contacts")
        mj = _mujoco_usd(scene, tmp)
        print(f"{'format':<6} {'mujoco.usd [MB]':>16} {'remos_sim [MB]':>15} {'smaller x':>10} "
              f"{'mujoco.usd [s]':>15} {'remos_sim [s]':>14} {'faster x':>9}")
        for ft in ("usdc", "usda"):
            out = tmp / f"ours.{ft}"
            sec = _ours(sim, out)
            size = out.stat().st_size
            mj_size, mj_s = mj[ft]
            print(f"{ft:<6} {mj_size / 1e6:>16.3f} {size / 1e6:>15.3f} {mj_size / size:>10.1f} "
                  f"{mj_s:>15.3f} {sec:>14.3f} {mj_s / sec:>9.1f}")
        if args.render:
            from remos_sim.export.render import RenderConfig, render_frames

            print(f"{'render 640x360':<28} {'frames/s':>9}  (video plays at {scene.fps:g} fps)")
            for label, cfg in (("default", {}), ("--ghost", {"ghost": True}), ("--antialias", {"antialias": True})):
                t0, n = time.perf_counter(), 0
                for _ in render_frames(scene, config=RenderConfig(**cfg)):
                    n += 1
                print(f"{label:<28} {n / (time.perf_counter() - t0):>9.1f}")
            print(f"load average: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.exit(main())
