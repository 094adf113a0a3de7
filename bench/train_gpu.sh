#!/usr/bin/env bash
# The GPU path of issue 20 (see bench/train_gpu.py): train the paper's size with adaLN conditioning, rotary
# positions and 5 s of actor context on a CUDA device within 9 minutes, export, score on DATA/val, run
# bench/bench_mjwarp.py.   usage: bash bench/train_gpu.sh DATA OUT [--device cpu --max-steps 3 ...]
set -euo pipefail
if [ "$#" -lt 2 ]; then
  echo "usage: bash bench/train_gpu.sh DATA OUT [options of bench/train_gpu.py]" >&2
  exit 2
fi
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
exec "${PYTHON:-python}" "$here/train_gpu.py" "$@"
