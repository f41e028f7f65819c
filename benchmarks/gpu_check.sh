#!/usr/bin/env bash
# One prepared device check (issue 8): warp backend env throughput at 4096 worlds and 50 PPO
# iterations, printing steps/s and seconds per iteration; budgeted to finish within 8 minutes.
#
#   benchmarks/gpu_check.sh            # on a GPU machine (needs the project's .venv with mujoco-warp)
#   benchmarks/gpu_check.sh --tiny     # the same script on a CPU with tiny sizes (what the test runs)
#
# Installs nothing: it uses the interpreter in .venv (or $PYTHON) as it is.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-.venv/bin/python}"
if [[ "${1:-}" == "--tiny" ]]; then
  exec timeout 300 "$PY" benchmarks/gpu_check.py --backend cpu --worlds 4 --iterations 2 --seconds 1 --tiny --objects 2
fi
"$PY" - <<'PY'
import importlib.util, sys
missing = [m for m in ("mujoco_warp", "warp") if importlib.util.find_spec(m) is None]
if missing:
    sys.exit(f"gpu_check: {missing} not installed in this interpreter (pip install -e '.[warp]')")
PY
exec timeout 480 "$PY" benchmarks/gpu_check.py --backend warp --worlds 4096 --iterations 50 --seconds 20
