"""The experiments still run against the package as it is: each script's --help (its
imports and the names it uses at import), and a tiny run of those that drive the chains
through the supported hooks (layout.Layout, StepBuild.extra_options,
Chains.profile_launches) instead of patching internals."""
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCRIPTS = sorted(p.name for p in (ROOT / "experiments").glob("*.py") if "argparse" in p.read_text())


def _run(script, *args, timeout=300):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, str(ROOT / "experiments" / script), *args], capture_output=True,
                          text=True, timeout=timeout, env=env, cwd=str(ROOT))


@pytest.mark.parametrize("script", SCRIPTS)
def test_an_experiment_starts(script):
    r = _run(script, "--help", timeout=120)
    assert r.returncode == 0 and "usage" in r.stdout.lower(), r.stderr[-2000:]


TINY = {
    "kernel_times.py": ("--chains", "256", "--variants", "metropolis-T1,nodiv", "--precision", "f32",
                        "--rounds", "1"),
    "option_ab.py": ("LRT_UNUSED_SWITCH", "0,1", "--new-switch", "--variants", "metropolis-T1", "--precisions", "f32",
                     "--chains", "256", "--rounds", "1"),
    "local_size.py": ("--chains", "256", "--variants", "metropolis-T1", "--precisions", "f32", "--rounds", "1"),
}


@pytest.mark.parametrize("script", sorted(TINY))
def test_an_experiment_runs_at_a_tiny_size(script):
    r = _run(script, *TINY[script])
    assert r.returncode == 0, r.stderr[-3000:]
    assert "metropolis-T1" in r.stdout, r.stdout[-2000:]
