"""The typed run and sweep configurations: made once, checked as they are made, and the
same after a round trip through the files that keep them (old formats included)."""
import json

import pytest

from lrt_cl.core.errors import UsageError
from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import StepParams
from lrt_cl.core.variants import get_variant
from lrt_cl.mcmc.run import run
from lrt_cl.mcmc.run_config import RUN_FORMAT, RunConfig, RunSpec
from lrt_cl.study.sweep_params import SweepParams


def test_a_run_record_keeps_its_config_and_reads_it_back(queue):
    rec = run("metropolis", 100, 0.25, 2048, chains=256, seed=3, queue=queue, progress=False)
    d = json.loads(str(rec["config"]))
    assert d["format"] == RUN_FORMAT and d["variant"] == "metropolis" and d["chains"] == 256
    c = RunConfig.from_json(d)
    assert c.variant is get_variant("metropolis") and c.params.dt_fixed == d["dt_fixed"] and c.schedule is not None
    assert c.to_json() == d
    assert d["estimator"] == c.estimator == "expected" == str(rec["estimator"])      # metropolis's default
    # a record from before the format was numbered: no format, no broken_term, no layout or schedule,
    # no estimator (the current histogram alone)
    old = {k: v for k, v in d.items() if k not in ("format", "broken_term", "layout", "schedule", "estimator")}
    o = RunConfig.from_json(old)
    assert o.build == c.build and o.params == c.params and o.layout is None and o.schedule is None
    assert o.estimator == "current"
    with pytest.raises(UsageError, match="format 99"):
        RunConfig.from_json(dict(d, format=99))


def test_the_step_params_keep_kappa_and_form_its_square_in_float64():
    p = StepParams.defaults(Scene.cell(100, 0.25), "f32", kappa=0.7)
    import numpy as np
    args = p.kernel_args(np.float32)
    assert args[-1] == np.float32(0.7 ** 2) and StepParams.from_json(p.to_json()) == p
    with pytest.raises(UsageError, match="kappa must be a positive number"):
        StepParams.defaults(Scene.cell(100, 0.25), "f64", kappa=-1)


@pytest.mark.parametrize("bad, match", [
    (dict(variant="no-such"), "unknown variant"),
    (dict(steps=None), "give steps, seconds or target_mcse"),
    (dict(seed=2 ** 32), "seed must be an integer in"),
    (dict(dt_max=0.1, variant="metropolis"), "would ignore dt_max"),
    (dict(chains=2.5), "chains must be a positive integer"),
    (dict(estimator="mean"), "estimator must be one of current, expected"),
])
def test_a_run_spec_is_refused_as_it_is_made(bad, match):
    kw = dict(dict(variant="full", scene=Scene.cell(100, 0.25)), **bad)
    with pytest.raises(UsageError, match=match):
        RunSpec(**kw)


def test_sweep_params_round_trip_and_read_an_old_manifest():
    p = SweepParams(g=[100], ra=[0.25], variants=["5", "full"], steps=1e3, chains=64)
    assert p.variants == ("metropolis", "full") and p.reference_method == "quadrature"
    assert SweepParams.from_json(json.loads(json.dumps(p.to_json()))) == p
    # a sweep from before the quadrature: Monte Carlo references, no reference_method
    old = dict(p.to_json(), reference_samples=2e7)
    del old["reference_method"]
    assert SweepParams.from_json(old).reference_method == "mc"
    with pytest.raises(UsageError, match="reference_samples applies to reference_method 'mc' only"):
        SweepParams(reference_method="quadrature", reference_samples=1e6)
