"""The sweep's results directory: exact resume after kill -9, tamper and
foreign-file detection, the Dask path, and the CLI's handling of bad input."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from lrt_cl.core.errors import SweepError
from lrt_cl.study.sweeper import load_results, resume, sweep

#: 2e6 steps: long enough that the second run of the kill -9 test (full: ~2000
#: steps of 1024 chains, 2.6 s at the measured 7.4e5 steps/s) is still running
#: 0.1 s after its first checkpoint (0.3 s in); with 3e5 steps the faster
#: kernels finished it inside that window
SMALL = dict(g=[100.0], ra=[0.25], steps=2e6, chains=1024, reference_samples=2e5, seed=3)


def _counts(out):
    """Both histograms of every run (the expected values as well: a resume must restore them)."""
    res = load_results(out)
    return {k: np.concatenate([r["counts_by_group"].astype(np.float64), r["expected_by_group"]])
            for k, r in res["runs"].items()}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("sweep") / "a")
    sweep(out, variants=["metropolis", "full"], quiet=True, log=lambda m: None, **SMALL)
    return out


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "lrt_cl.cli", *args], capture_output=True, text=True, **kw)


def test_resume_after_kill_9_gives_identical_counts(uninterrupted, tmp_path):
    out = str(tmp_path / "b")
    args = ["sweep", "--g", "100", "--ra", "0.25", "--variants", "metropolis,full", "--steps", f"{SMALL['steps']:g}",
            "--chains", "1024", "--reference-samples", "2e5", "--seed", "3", "--checkpoint-interval", "0.3",
            "--quiet", "--out", out]
    proc = subprocess.Popen([sys.executable, "-m", "lrt_cl.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    ptr = os.path.join(out, "checkpoints", "g100_ra0.25_full.json")
    deadline = time.time() + 240
    while not os.path.exists(ptr) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep finished before a checkpoint of the second run was written"
    time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    m = json.load(open(os.path.join(out, "manifest.json")))
    assert [r["status"] for r in m["runs"]] == ["done", "running"]
    resume(out, quiet=True, log=lambda msg: None)
    a, b = _counts(uninterrupted), _counts(out)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert os.listdir(os.path.join(out, "checkpoints")) == []


def test_tampered_and_foreign_files_are_rejected(uninterrupted, tmp_path):
    import shutil
    out = str(tmp_path / "c")
    shutil.copytree(uninterrupted, out)
    run_file = os.path.join(out, "runs", "g100_ra0.25_full.npz")
    data = bytearray(open(run_file, "rb").read())
    data[len(data) // 2] ^= 0xFF
    open(run_file, "wb").write(bytes(data))
    before = open(run_file, "rb").read()
    with pytest.raises(SweepError, match="sha256"):
        load_results(out)
    with pytest.raises(SweepError, match="sha256"):
        resume(out, quiet=True, log=lambda m: None)
    assert open(run_file, "rb").read() == before           # never overwritten
    r = _cli("plot", out)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "sha256" in r.stderr
    # a directory that is not a sweep, and a manifest of another format
    with pytest.raises(SweepError, match="not a sweep"):
        resume(str(tmp_path), quiet=True)
    json.dump({"format": "something-else"}, open(os.path.join(out, "manifest.json"), "w"))
    with pytest.raises(SweepError, match="not an lrt_cl sweep"):
        load_results(out)
    with pytest.raises(SweepError, match="already holds|not empty"):
        sweep(out, variants=["metropolis"], quiet=True, **SMALL)


def test_dask_path_matches_local(uninterrupted, tmp_path):
    distributed = pytest.importorskip("distributed")
    out = str(tmp_path / "d")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        sweep(out, variants=["metropolis", "full"], quiet=True, log=lambda m: None, dask=client, **SMALL)
    a, b = _counts(uninterrupted), _counts(out)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


@pytest.mark.parametrize("args, needle", [
    (["run", "--variant", "nope", "--g", "100", "--ra", "0.25", "--steps", "10", "--out", "x.npz"], "unknown variant 'nope'"),
    (["run", "--variant", "full", "--g", "nan", "--ra", "0.25", "--steps", "10", "--out", "x.npz"], "finite"),
    (["run", "--variant", "full", "--g", "100", "--ra", "5", "--steps", "10", "--out", "/tmp/x.npz"], "ra must lie"),
    (["run", "--variant", "full", "--g", "100", "--ra", "0.25", "--steps", "-3", "--out", "x.npz"], "positive"),
    (["reference", "--g", "100", "--ra", "0.25", "--out", "/nonexistent/dir/r.npz"], "does not exist"),
    (["run", "--variant", "full", "--g", "100", "--ra", "0.25", "--steps", "10", "--device", "9:9",
      "--out", "/tmp/x.npz"], "unknown device"),
    (["sweep", "--steps", "10"], "--out"),
    (["sweep", "--g", "100,abc", "--steps", "10", "--out", "/tmp/never"], "comma-separated"),
    (["plot", "/nonexistent"], "not a sweep"),
    (["bench", "--variants", "bogus"], "unknown variant"),
])
def test_cli_bad_input_is_one_line_and_exit_2(args, needle, tmp_path):
    r = _cli(*args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr
    assert r.stderr.strip().count("\n") <= 1 or "usage:" in r.stderr   # argparse adds its usage line
    assert not os.path.exists(tmp_path / "x.npz")


def test_resume_with_other_parameters_is_refused_naming_them(uninterrupted):
    before = open(os.path.join(uninterrupted, "manifest.json")).read()
    r = _cli("sweep", "--resume", uninterrupted, "--chains", "2048", "--seed", "3", "--variants", "metropolis",
             "--quiet")
    assert r.returncode == 2, r.stderr
    assert "chains (asked 2048, the sweep has 1024)" in r.stderr and "variants" in r.stderr
    assert "seed" not in r.stderr.split("parameters:")[1]          # the same seed is not a difference
    assert open(os.path.join(uninterrupted, "manifest.json")).read() == before
    # the same parameters, or none: resumes (here: nothing left to do)
    r = _cli("sweep", "--resume", uninterrupted, "--chains", "1024", "--quiet")
    assert r.returncode == 0, r.stderr


def test_demo_on_a_directory_with_other_budgets_is_refused(uninterrupted):
    r = _cli("demo", "--out", uninterrupted, "--chains", "1024", "--seed", "3", "--samples", "2e5", "--quiet")
    assert r.returncode == 2, r.stderr
    assert "resuming it" in r.stdout and "steps (asked None" not in r.stderr
    assert "seconds (asked 8.0, the sweep has None)" in r.stderr


def test_a_second_writer_is_refused_with_the_holders_pid(uninterrupted, lock_holder):
    holder = lock_holder(uninterrupted)
    r = _cli("sweep", "--resume", uninterrupted, "--quiet")
    assert r.returncode == 2 and f"being written by process {holder.pid}" in r.stderr, r.stderr
    holder.kill()
    holder.wait()
    assert _cli("sweep", "--resume", uninterrupted, "--quiet").returncode == 0   # a dead holder blocks nothing


def test_a_sweep_with_a_time_budget(tmp_path):
    out = str(tmp_path / "t")
    m = sweep(out, g=[100.0], ra=[0.25], variants=["metropolis-T1"], steps=None, seconds=0.5, chains=256,
              reference_samples=2e5, seed=1, quiet=True, log=lambda msg: None)
    rec = load_results(out)["runs"]["g100_ra0.25_metropolis-T1"]
    assert m["params"]["seconds"] == 0.5 and m["params"]["steps"] is None
    assert str(rec["stopped"]) == "seconds" and 0.5 <= float(rec["seconds"]) < 1.5
    from lrt_cl.report.plotting import summary_markdown
    assert "0.5 device seconds per run" in summary_markdown(load_results(out))


def test_runs_stop_at_a_target_mcse(tmp_path):
    """--target-mcse: a run ends at the first record point whose MCSE estimate (of its
    estimator: metropolis-T1's default, the expected values) is at most the target, and says
    so, with a point added where the target should be reached; a target out of reach leaves
    the run to its steps."""
    out = str(tmp_path / "t")
    m = sweep(out, g=[100.0], ra=[0.25], variants=["metropolis-T1"], steps=None, target_mcse=0.08, chains=256,
              reference_samples=2e5, seed=1, quiet=True, log=lambda msg: None)
    rec = load_results(out)["runs"]["g100_ra0.25_metropolis-T1"]
    assert m["params"]["target_mcse"] == 0.08 and m["runs"][0]["summary"]["stopped"] == "target"
    assert str(rec["estimator"]) == "expected" == m["runs"][0]["summary"]["estimator"]
    mcse = np.asarray(rec["err_mcse_expected"])
    assert str(rec["stopped"]) == "target" and mcse[-1] <= 0.08 < mcse[-2]
    assert float(rec["eps_mcse_expected"]) == mcse[-1] and int(rec["steps"]) == int(rec["err_steps"][-1])
    # the stop comes at most at the extra point where MCSE^2 * steps constant put the crossing
    # (RunSession._target_point), not a record spacing (x1.26) past the last point above the target
    steps = np.asarray(rec["err_steps"], np.float64)
    assert steps[-1] <= max(1.01 * steps[-2] * (mcse[-2] / 0.08) ** 2, 1.02 * steps[-2]) + 2 * 256
    from lrt_cl.mcmc.run import run
    ref = load_results(out)["references"]["g100_ra0.25"]
    capped = run("metropolis-T1", 100.0, 0.25, steps=256 * 50, target_mcse=1e-6, chains=256, reference=ref,
                 progress=False)
    assert str(capped["stopped"]) == "steps" and int(capped["steps"]) == 256 * 50
    with pytest.raises(ValueError, match="target_mcse"):
        run("metropolis-T1", 100.0, 0.25, steps=None, target_mcse=-1, chains=256, reference=ref)


def test_a_run_adds_a_record_point_where_its_mcse_should_reach_the_target():
    """RunSession._target_point: from MCSE^2 * steps constant at the last record point, the
    iteration where the MCSE crosses the target, 1 % further and at least 2 % past this
    point; none once the target is reached, past the run's last iteration, or without a
    finite MCSE."""
    from types import SimpleNamespace

    from lrt_cl.core.estimators import RECORD_KEYS
    from lrt_cl.mcmc.run import RunSession
    key = RECORD_KEYS["expected"]["err_mcse"]

    def point(mcse, done=1000, target=0.01, iterations=10 ** 6, chains=64):
        cfg = SimpleNamespace(target_mcse=target, estimator="expected", iterations=iterations, chains=chains)
        series = {key: [0.5, mcse], "err_steps": [done // 2 * chains, done * chains]}
        return RunSession._target_point(SimpleNamespace(config=cfg, series=series, done=done + 37))
    assert point(0.02) == int(1.01 * 4000) + 1
    assert point(0.01001) == int(1.02 * 1000) + 1
    assert point(0.01) is None and point(0.005) is None and point(float("nan")) is None
    assert point(0.02, iterations=4000) is None and point(0.02, target=None) is None
