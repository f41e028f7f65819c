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


def test_a_failure_with_cuda_graphs_is_reported_and_measured_again_without(monkeypatch, capsys):
    """The device run is scarce: an environment that fails with graphs on is rebuilt with them off."""
    import dataclasses
    import importlib
    import sys

    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))  # gpu_check imports env_speed beside it
    check = importlib.import_module("gpu_check")
    seen: list[bool] = []
    real_measure, real_env = check.measure, check.TrackingEnv

    def flaky(env, seconds):
        seen.append(env.cfg.cuda_graphs)
        if len(seen) == 1:
            raise RuntimeError("capture failed")
        return real_measure(env, seconds)

    # stand-in for a GPU: the worlds run on the CPU backend, the graphs setting is what the env was asked for
    monkeypatch.setattr(check, "TrackingEnv", lambda bank, cfg: real_env(bank, dataclasses.replace(cfg, backend="cpu")))
    monkeypatch.setattr(check, "measure", flaky)
    monkeypatch.setattr(sys, "argv", ["gpu_check.py", "--backend", "warp", "--worlds", "4", "--iterations", "1",
                                      "--seconds", "0.3", "--tiny", "--objects", "2"])
    check.main()
    lines = capsys.readouterr().out.strip().splitlines()
    env_line, last = json.loads(lines[0]), json.loads(lines[-1])
    assert seen == [True, False]
    assert env_line["part"] == "environment" and env_line["env_steps_per_s"] > 0
    assert last["errors"] == ["with CUDA graphs: RuntimeError: capture failed"]
    assert last["cuda_graphs"] is False and last["iterations"] == 1 and last["seconds_per_iteration"] > 0
