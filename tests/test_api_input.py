"""Bad input at every Python entry point (issue 6.3): each call fails fast with
one clear exception naming what is wrong, before computing or writing anything.
(The CLI's exit-2 behaviour is tested in test_sweep.py.)"""
import os
import types

import numpy as np
import pytest

import lrt_cl
from lrt_cl.core.errors import DeviceError, ResultFileError, SceneError, SweepError
from lrt_cl.core.scene import Scene
from lrt_cl.mcmc.run import load_run
from lrt_cl.opencl.kernel_build import build_program
from lrt_cl.references.store import load_reference
from lrt_cl.study.bench import run_bench

NAN = float("nan")
RUN = dict(variant="metropolis", g=100, ra=0.25, steps=1e3, chains=64)


def _run(**kw):
    args = dict(RUN, **kw)
    return lrt_cl.run(args.pop("variant"), args.pop("g"), args.pop("ra"), progress=False, **args)


@pytest.mark.parametrize("kw, error, needle", [
    (dict(variant="mala"), ValueError, "unknown variant 'mala'"),
    (dict(variant=None), ValueError, "unknown variant"),
    (dict(steps=NAN), ValueError, "steps"),
    (dict(steps="many"), ValueError, "steps must be a number"),
    (dict(steps=-1), ValueError, "steps"),
    (dict(chains=0), ValueError, "chains"),
    (dict(chains=2.5), ValueError, "chains"),
    (dict(precision="f16"), ValueError, "precision"),
    (dict(seed=-1), ValueError, "seed"),
    (dict(seed=2 ** 40), ValueError, "seed"),
    (dict(start="random"), ValueError, "start"),
    (dict(start=np.zeros((64, 5))), ValueError, "start states must be"),
    (dict(start=np.full((64, 6), NAN)), ValueError, "start states must be"),
    (dict(start=np.zeros((32, 6))), ValueError, "32 start states given for 64 chains"),
    (dict(start=np.zeros((64, 6))), ValueError, "not valid paths"),
    (dict(start="/no/such/states.npz"), ResultFileError, "does not exist"),
    (dict(kappa=float("inf")), ValueError, "kappa"),
    (dict(h=0), ValueError, "h must"),
    (dict(dt_max=NAN), ValueError, "dt_max"),
    (dict(groups=0), ValueError, "groups"),
    (dict(ra=None), ValueError, "give g and ra"),
    (dict(g=NAN), SceneError, "g"),
    (dict(g="glossy"), (SceneError, ValueError), "g"),
    (dict(ra=5.0), SceneError, "section"),
    (dict(ra=-0.1), SceneError, "r"),
    (dict(device="no-such-device"), DeviceError, "no-such-device"),
    (dict(reference="/no/such/reference.npz"), ResultFileError, "does not exist"),
    (dict(reference={"rho": [1.0]}), ResultFileError, "rho_err"),
    (dict(reference={"rho": np.full(3, NAN), "rho_err": np.ones(3)}), ResultFileError, "finite"),
    (dict(reference={"rho": np.ones(3), "rho_err": np.ones(3)}), ValueError, "bins"),
])
def test_run_rejects(kw, error, needle):
    with pytest.raises(error, match=needle.replace("(", r"\(")):
        _run(**kw)


@pytest.mark.parametrize("kw, needle", [
    (dict(samples=NAN), "samples"),
    (dict(samples="1e6x"), "samples"),
    (dict(seed=-3), "seed"),
    (dict(batches=1), "batches"),
    (dict(precision="double"), "precision"),
    (dict(theta_fraction=NAN), "theta_fraction"),
])
def test_reference_rejects(kw, needle):
    with pytest.raises(ValueError, match=needle):
        lrt_cl.reference(100, 0.25, method="mc", **dict(dict(samples=1e4, cache=False), **kw))


def test_scene_rejects_nan_and_wrong_types():
    for bad in (dict(g1=NAN), dict(g2=-1.0), dict(ra=float("inf")), dict(bins=0), dict(bins=2.5)):
        with pytest.raises(SceneError):
            Scene(**bad)


@pytest.mark.parametrize("kw, error, needle", [
    (dict(variants=["bogus"]), ValueError, "unknown variant"),
    (dict(g=[]), ValueError, "g"),
    (dict(g=[NAN]), SceneError, "g"),
    (dict(ra=[0.25, "wide"]), ValueError, "ra"),
    (dict(steps=NAN), ValueError, "steps"),
    (dict(chains=0), ValueError, "chains"),
    (dict(precision="f128"), ValueError, "precision"),
    (dict(reference_eps=2.0), ValueError, "reference_eps"),
    (dict(seed=-1), ValueError, "seed"),
])
def test_sweep_rejects_before_writing(tmp_path, kw, error, needle):
    out = tmp_path / "sweep"
    with pytest.raises(error, match=needle):
        lrt_cl.sweep(str(out), **dict(dict(steps=1e3, chains=64, quiet=True), **kw))
    assert not out.exists()


def test_sweep_refuses_an_unwritable_place(tmp_path):
    f = tmp_path / "file"
    f.write_text("precious")
    with pytest.raises(SweepError, match="not a writable directory"):
        lrt_cl.sweep(str(f / "sub"), steps=1e3, quiet=True)
    assert f.read_text() == "precious"
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("root can write into a 0500 directory; the file-as-parent case above ran")
        with pytest.raises(SweepError, match="not a writable directory"):
            lrt_cl.sweep(str(ro / "new"), steps=1e3, quiet=True)
    finally:
        ro.chmod(0o700)


def test_results_files_truncated_foreign_or_pickled(tmp_path):
    good = tmp_path / "ref.npz"
    np.savez(good, rho=np.ones(4), rho_err=np.ones(4), edges_deg=np.arange(5.0), samples=np.int64(10),
             seconds=np.float64(1), eps_est=np.float64(0.1), config=np.str_("{}"))
    assert load_reference(str(good))["samples"] == 10
    raw = good.read_bytes()
    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes(raw[: len(raw) // 2])
    for loader in (load_reference, load_run, lrt_cl.load_results):
        with pytest.raises(ResultFileError):
            loader(str(trunc))
    with pytest.raises(ResultFileError, match="is not a run file"):
        load_run(str(good))                              # a reference is foreign to the run loader
    nan = tmp_path / "nan.npz"
    np.savez(nan, rho=np.full(4, NAN), rho_err=np.ones(4), edges_deg=np.arange(5.0), samples=np.int64(10),
             seconds=np.float64(1), eps_est=np.float64(0.1), config=np.str_("{}"))
    with pytest.raises(ResultFileError, match="finite"):
        load_reference(str(nan))
    # an object array would need unpickling: refused, and the pickle never runs
    marker = tmp_path / "unpickled"
    evil = tmp_path / "evil.npz"
    np.savez(evil, rho=np.array([_Evil(str(marker))], dtype=object), rho_err=np.ones(1),
             edges_deg=np.arange(2.0), samples=np.int64(1), seconds=np.float64(1), eps_est=np.float64(0.1), config=np.str_("{}"))
    with pytest.raises(ResultFileError, match="not a readable"):
        load_reference(str(evil))
    assert not marker.exists()


class _Evil:
    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_float64_on_a_device_without_fp64_is_refused():
    # no such device here: a context whose only device reports no double support
    dev = types.SimpleNamespace(double_fp_config=0, name="fp32-only-gpu")
    ctx = types.SimpleNamespace(devices=[dev], int_ptr=0)
    with pytest.raises(DeviceError, match="fp32-only-gpu has no fp64 support; use --precision f32"):
        build_program(ctx, Scene.cell(100, 0.25), "f64", "entry/step.cl", {})


def test_bench_rejects_unknown_variant_and_precision():
    with pytest.raises(ValueError, match="unknown variant"):
        run_bench(variants=["bogus"], numpy_peer=False, emit=lambda r: None)
    with pytest.raises(ValueError, match="precision"):
        run_bench(variants=["metropolis"], precisions=("f8",), numpy_peer=False, emit=lambda r: None)
