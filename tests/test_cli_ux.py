"""What the command line and the long-running calls tell their user: options a
variant would ignore, rounded step counts, the reference used, progress off a
terminal, time budgets, one writer per results directory, internal errors, and
cache keys that follow the kernels."""
import io
import os
import subprocess
import sys

import numpy as np
import pytest

import lrt_cl
from lrt_cl.cli.main import main
from lrt_cl.core import progress
from lrt_cl.core.buffers import prepare_states


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "lrt_cl.cli", *args], capture_output=True, text=True, **kw)


RUN = ["run", "--g", "100", "--ra", "0.25", "--chains", "64", "--quiet"]


@pytest.mark.parametrize("variant, option, needle", [
    ("full", ["--dt", "0.01"], "adaptive-dt variant and would ignore dt"),
    ("metropolis", ["--dt-max", "0.2"], "fixed-dt variant and would ignore dt_max"),
    ("metropolis-T1", ["--kappa", "2"], "would ignore kappa"),
])
def test_options_a_variant_ignores_are_refused(tmp_path, variant, option, needle):
    r = _cli(*RUN, "--variant", variant, "--steps", "640", *option, "--out", str(tmp_path / "x.npz"))
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert not (tmp_path / "x.npz").exists()


def test_run_says_how_it_rounded_and_which_reference_it_used(tmp_path):
    r = _cli(*RUN, "--variant", "metropolis-T1", "--steps", "1000", "--out", str(tmp_path / "x.npz"))
    assert r.returncode == 0, r.stderr
    assert "not a multiple of 64 chains; running 1024 steps" in r.stderr
    assert "no --reference given" in r.stderr and "eps_est" in r.stderr
    assert int(lrt_cl.load_run(str(tmp_path / "x.npz"))["steps"]) == 1024


def test_a_run_continues_from_the_states_another_left(tmp_path):
    first, states = tmp_path / "first.npz", tmp_path / "states.npz"
    r = _cli(*RUN, "--variant", "metropolis", "--steps", "6400", "--seed", "3", "--out", str(first),
             "--save-states", str(states))
    assert r.returncode == 0 and "states ->" in r.stdout, r.stderr
    held, source = lrt_cl.load_states(str(states))
    assert held.shape == (64, 6) and source["steps"] == 6400 and source["variant"] == "metropolis"
    # the chain count comes from the file; the chains start where the first run left them (v1 and w
    # renormalised, as every start is: buffers.prepare_states)
    s = lrt_cl.RunSession.new(lrt_cl.RunSpec("nodiv", lrt_cl.Scene.cell(100, 0.25), 640, start=str(states), seed=4))
    assert s.config.chains == 64 and s.config.start["mode"] == "states"
    assert s.config.start["source"]["file"] == str(states) and len(s.config.start["sha256"]) == 64
    np.testing.assert_array_equal(s.ens.states(), prepare_states(held, np.float64))
    np.testing.assert_allclose(s.ens.states(), held, rtol=0, atol=1e-15)
    r = _cli(*RUN[:-3], "--quiet", "--variant", "nodiv", "--steps", "640", "--start", str(states),
             "--out", str(tmp_path / "second.npz"))
    assert r.returncode == 0, r.stderr
    assert int(lrt_cl.load_run(str(tmp_path / "second.npz"))["steps"]) == 640


def test_a_time_budget_ends_the_run():
    rec = lrt_cl.run("metropolis", 100, 0.25, steps=None, seconds=1.0, chains=256, progress=False)
    assert str(rec["stopped"]) == "seconds"
    # the last chunk is sized to end near the budget: past it by one chunk's rate error at most
    assert 1.0 <= float(rec["seconds"]) < 2.0
    assert rec["err_steps"][-1] == rec["steps"] and rec["err_seconds"][-1] == pytest.approx(float(rec["seconds"]))
    rec = lrt_cl.run("metropolis", 100, 0.25, steps=2560, seconds=100.0, chains=256, progress=False)
    assert str(rec["stopped"]) == "steps" and int(rec["steps"]) == 2560


def test_progress_off_a_terminal_is_plain_lines_at_most_every_interval(monkeypatch):
    clock = [1000.0]
    monkeypatch.setattr(progress.time, "perf_counter", lambda: clock[0])
    out = io.StringIO()          # not a terminal
    bar = progress.Progress(100, "run x", "steps", stream=out)
    bar.update(10)
    clock[0] += 5
    bar.update(20)
    assert out.getvalue() == ""                      # under LINE_INTERVAL since the start
    clock[0] += progress.LINE_INTERVAL
    bar.update(50)
    clock[0] += 1
    bar.update(100)                                  # the end: always a line
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in out.getvalue()
    assert lines[0].startswith("run x:") and "50/100 steps" in lines[0] and "ETA" in lines[0]
    assert "100/100" in lines[1]
    quiet = io.StringIO()
    progress.Progress(100, "q", stream=quiet, enabled=False).update(100)
    assert quiet.getvalue() == ""
    # a resumed run: the rate and the ETA count only the work done since this bar began
    out = io.StringIO()
    bar = progress.Progress(1000, "resumed", "steps", stream=out, initial=600)
    clock[0] += progress.LINE_INTERVAL
    bar.update(700)
    assert "700/1e+03 steps 10/s ETA 0:30" in out.getvalue(), out.getvalue()


def test_an_internal_error_is_not_dressed_as_bad_input(monkeypatch, capsys):
    def bug(a):
        return 1 / 0
    from lrt_cl.cli import devices as devices_command
    monkeypatch.setattr(devices_command, "main", bug)
    assert main(["devices"]) == 3
    err = capsys.readouterr().err
    assert "internal error: ZeroDivisionError" in err and "lrt-cl: error" not in err
    path = err.split("the traceback is in ")[1].split(";")[0]
    text = open(path).read()
    os.unlink(path)
    assert "Traceback" in text and "1 / 0" in text


def test_the_reference_cache_follows_the_kernel_sources(monkeypatch, tmp_path):
    import importlib
    refmod = importlib.import_module("lrt_cl.references.monte_carlo")
    monkeypatch.setenv("LRT_CL_CACHE", str(tmp_path))
    cached = lambda: len(os.listdir(tmp_path / "reference"))      # noqa: E731
    a = refmod.mc_reference(100, 0.25, 1e5, seed=4)
    refmod.mc_reference(100, 0.25, 1e5, seed=4)
    assert cached() == 1
    monkeypatch.setattr(refmod, "sources_hash", lambda: "an edited kernel")
    b = refmod.mc_reference(100, 0.25, 1e5, seed=4)
    assert cached() == 2                              # recomputed, not served from the old entry
    np.testing.assert_array_equal(a["rho"], b["rho"])


def test_one_writer_per_results_directory(tmp_path, lock_holder):
    from lrt_cl.core.errors import ResultFileError
    from lrt_cl.core.results_io import DirectoryLock
    holder = lock_holder(tmp_path)
    with pytest.raises(ResultFileError, match=f"being written by process {holder.pid}"):
        DirectoryLock(str(tmp_path)).__enter__()
    holder.kill()
    holder.wait()
    # the killed holder's lock file is still there, and blocks nothing
    assert (tmp_path / ".lock").exists()
    with DirectoryLock(str(tmp_path)):
        assert open(tmp_path / ".lock").read().strip() == str(os.getpid())
