#!/usr/bin/env bash
# One prepared device check (issues 7, 8): warp backend env throughput at 4096 worlds and 50 PPO
# iterations, printing steps/s and seconds per iteration; budgeted to finish within 6 minutes
# (leaving room in a 15-minute device lease for a rerun, e.g. `--bundle --no-graphs`).
#
#   benchmarks/gpu_check.sh            # a GPU machine with the project installed (.venv with mujoco-warp)
#   benchmarks/gpu_check.sh --receive  # a lent device machine: keep the bundle part this call carried
#   benchmarks/gpu_check.sh --bundle   # a lent device machine: unpack the carried bundle, then run
#   benchmarks/gpu_check.sh --tiny     # the same script on a CPU with tiny sizes (what the test runs)
# Further options go to gpu_check.py (e.g. `--bundle --no-graphs`).
#
# A lent device machine has a CUDA PyTorch but no mujoco/warp and no package index: pack the bundle
# here first (benchmarks/gpu_bundle.py pack; it prints the calls), then make one call per part,
# back to back, carrying .gpu/1, .gpu/2, ...: --receive in each but the last, --bundle in the last.
# Installs nothing into the interpreter: it uses .venv (or $PYTHON), or the bundle via PYTHONPATH.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-.venv/bin/python}"
extra=()
mode="${1:-}"
case "$mode" in --tiny|--receive|--bundle) shift ;; esac
case "$mode" in
  --tiny)
    exec timeout 300 "$PY" benchmarks/gpu_check.py --backend cpu --worlds 4 --iterations 2 --seconds 1 --tiny --objects 2 ;;
  --receive)
    exec "${PYTHON:-python3}" benchmarks/gpu_bundle.py receive ;;
  --bundle)
    PY="${PYTHON:-python3}"
    # a rerun on the same warm machine may carry nothing: the parts received before are kept
    if compgen -G ".gpu/*/manifest.json" > /dev/null; then "$PY" benchmarks/gpu_bundle.py receive; fi
    root="$("$PY" benchmarks/gpu_bundle.py unpack)"
    export PYTHONPATH="$PWD:$root/site${PYTHONPATH:+:$PYTHONPATH}"
    if [[ -f "$root/references.npz" ]]; then extra=(--references "$root/references.npz"); fi
    export PYTHONUNBUFFERED=1 ;;
esac
"$PY" - <<'PY'
import importlib.util, sys
missing = [m for m in ("mujoco", "mujoco_warp", "warp") if importlib.util.find_spec(m) is None]
if missing:
    sys.exit(f"gpu_check: {missing} not importable by {sys.executable} (pip install -e '.[warp]', or --bundle)")
PY
exec timeout 360 "$PY" benchmarks/gpu_check.py --backend warp --worlds 4096 --iterations 50 --seconds 15 \
  --budget-s 330 "${extra[@]}" "$@"
