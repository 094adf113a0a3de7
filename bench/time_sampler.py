"""Issue 20's speed figure: seconds to sample one reaction to a 4 s clip with the default sampler.

    python bench/time_sampler.py --data data/synth_real                 # 6 test clips, no guidance, 1 thread
    python bench/time_sampler.py --data data/synth_real --guidance spatial --threads 2

Clips: every 30th file of DATA/test, their first 80 frames (4 s at 20 fps). One untimed warm-up, then each clip
sampled once (DDIM 20 steps, fused windows, the defaults of ``remos-sim sample``; ``--placement`` predicted: the
placement predictor read and its guidance applied inside the timed call), timed in this process (the
model loaded once). Prints the median, min and max seconds per clip. To compare two versions of the code, time
each tree's copy of this script as whole processes side by side (``farm-bench --vs``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=str(REPO / "models" / "remos-synth"))
    ap.add_argument("--data", required=True, help="data set folder (its test split)")
    ap.add_argument("--clips", type=int, default=6)
    ap.add_argument("--frames", type=int, default=80, help="frames per clip (80 = 4 s at 20 fps)")
    ap.add_argument("--steps", type=int, default=20, help="DDIM steps (the default sampler's)")
    ap.add_argument("--guidance", choices=("none", "spatial"), default="none")
    ap.add_argument("--placement", choices=("none", "predicted"), default="predicted",
                    help="placement guidance (default predicted, as remos-sim sample); timed with its predictor")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    args = ap.parse_args(argv)

    import torch

    from remos_sim.guidance import guidance_terms
    from remos_sim.motion.clip import load_pair
    from remos_sim.motion.dataset import list_split
    from remos_sim.nn.checkpoint import load_model
    from remos_sim.sampling import SampleConfig, placement_plan, synthesize_clip

    torch.set_num_threads(args.threads)
    model, _ = load_model(args.checkpoint)
    n = args.frames
    clips = [load_pair(p) for p in list_split(args.data, "test")[::30]]
    clips = [c.replace(actor=c.actor[:n], reactor=c.reactor[:n], extras={}) for c in clips if c.num_frames >= n]
    clips = clips[: args.clips]
    if not clips:
        print(f"error: no test clip in {args.data} has {n} frames", file=sys.stderr)
        return 2
    def guidance(clip) -> list:  # the predictor's reading of the actor is part of the time
        return guidance_terms(args.guidance, mask_threshold=model.config.mask_threshold,
                              placement=placement_plan(clip, args.placement))

    config = SampleConfig(steps=args.steps)
    synthesize_clip(clips[0], model, config, guidance=guidance(clips[0]))  # warm-up: first-call allocations
    seconds = []
    for c in clips:
        t0 = time.perf_counter()
        synthesize_clip(c, model, config, guidance=guidance(c))
        seconds.append(time.perf_counter() - t0)
    seconds.sort()
    print(f"{len(clips)} clips of {n} frames, DDIM {args.steps}, guidance {args.guidance}, placement "
          f"{args.placement}, {args.threads} thread(s): "
          f"median {seconds[len(seconds) // 2]:.2f} s, min {seconds[0]:.2f}, max {seconds[-1]:.2f} per sample")
    return 0


if __name__ == "__main__":
    sys.exit(main())
