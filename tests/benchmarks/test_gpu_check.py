"""benchmarks/gpu_check.sh runs to completion on the CPU with tiny sizes and ends with its JSON line."""

import json
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_gpu_check_tiny_on_cpu():
    import sys

    r = subprocess.run(["bash", str(ROOT / "benchmarks" / "gpu_check.sh"), "--tiny"], capture_output=True, text=True,
                       cwd=ROOT, env={"PYTHON": sys.executable, "PATH": "/usr/bin:/bin"}, timeout=400)
    assert r.returncode == 0, r.stderr[-3000:]
    last = json.loads(r.stdout.strip().splitlines()[-1])
    assert last["backend"] == "cpu" and last["worlds"] == 4 and last["iterations"] == 2
    assert last["env_steps_per_s"] > 0 and last["seconds_per_iteration"] > 0
