"""lrt_cl.study.planner and `lrt-cl plan`: the time-to-accuracy prediction from a pilot's
MCSE (eps^2 * seconds), its settledness check, the ranking and --run to the target."""
import json

import numpy as np
import pytest

from lrt_cl.cli.main import main
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import HASTINGS_VARIANTS, get_variant
from lrt_cl.study.planner import SETTLED_RATIO, best, cost_from_series, plan, planned_cases, predict


def test_cost_of_a_series_falling_like_steps_to_the_minus_half():
    steps = np.logspace(3, 6, 31)
    seconds = steps / 2e5
    mcse = 0.4 / np.sqrt(steps)
    c = cost_from_series(steps, seconds, mcse)
    assert c["settled"] and c["drift"] == pytest.approx(1.0)
    assert c["eps2_steps"] == pytest.approx(0.16) and c["eps2_seconds"] == pytest.approx(0.16 / 2e5)
    p = predict(c, 1e-3)
    assert p["steps"] == pytest.approx(1.6e5) and p["seconds"] == pytest.approx(0.8)


@pytest.mark.parametrize("power, settled", [(0.5, True), (0.42, True), (0.3, False), (0.0, False), (1.0, False)])
def test_a_series_that_still_drifts_is_not_settled(power, settled):
    """mcse ~ steps^-power: eps^2 * steps changes by 2^(1 - 2 power) between half and end."""
    steps = np.logspace(2, 5, 31)
    c = cost_from_series(steps, steps / 1e5, steps ** -power)
    assert c["drift"] == pytest.approx(2.0 ** (1 - 2 * power), rel=0.05)
    assert c["settled"] is settled
    assert (2.0 ** abs(1 - 2 * power) <= SETTLED_RATIO) is settled


def test_empty_or_zero_series_cost_infinity():
    assert cost_from_series([], [], [])["eps2_seconds"] == np.inf
    c = cost_from_series([10, 20], [1, 2], [0.0, 0.0])
    assert not c["settled"] and c["eps2_steps"] == np.inf


def test_float32_is_planned_everywhere_but_where_it_is_refused():
    """Float32's divergence term is the float64 drift on every cell (a float64 program's,
    variants.StepBuild.div_precision); the unadjusted nomala in float32 is refused where its
    chains leave float64's (variants.f32_unadjusted_refusal), and not planned there."""
    wide, narrow = Scene.cell(100.0, 0.25), Scene.cell(1e6, 0.25)

    def planned(scene, names=HASTINGS_VARIANTS):
        return [(v.name, p) for v, p in planned_cases(scene, [get_variant(v) for v in names])]
    assert ("full", "f32") in planned(wide) and ("full", "f32") in planned(narrow)
    assert ("nomala", "f32") in planned(wide, ["nomala"])
    assert planned(narrow, ["nomala"]) == [("nomala", "f64")]


def test_plan_ranks_pilots_and_the_best_fits_the_budget(queue):
    sc = Scene.cell(100.0, 0.25)
    rows = plan(sc, 0.01, budget=1e9, variants=["metropolis-T1", "metropolis"], precisions=["f64"],
                pilot_seconds=0.6, chains=512, queue=queue)
    assert [r["variant"] for r in rows] != [] and len(rows) == 2
    keys = [(not r["settled"], r["predicted_seconds"]) for r in rows]
    assert keys == sorted(keys)
    for r in rows:
        assert r["pilot_seconds"] >= 0.6 and r["pilot_steps"] > 0 and 0 < r["mcse"] < 1
        assert r["predicted_seconds"] == pytest.approx(r["mcse"] ** 2 * r["pilot_seconds"] / 1e-4)
        assert r["fits"] is True
        # each estimator's prediction from the same pilot; the row's is its estimator's
        both = r["by_estimator"]
        assert set(both) == {"current", "expected"} and both[r["estimator"]]["mcse"] == r["mcse"]
        for c in both.values():
            assert c["predicted_seconds"] == pytest.approx(c["mcse"] ** 2 * r["pilot_seconds"] / 1e-4)
        # a Metropolis pilot's two histograms differ (the rejections' weights)
        assert both["current"]["mcse"] != both["expected"]["mcse"]
    chosen = best(rows)
    assert chosen is None or (chosen["settled"] and chosen is next(r for r in rows if r["settled"]))
    with pytest.raises(ValueError, match="eps"):
        plan(sc, 2.0)
    with pytest.raises(ValueError, match="budget"):
        plan(sc, 0.01, budget=-1)


def test_plan_cli_runs_the_best_choice_to_the_target(tmp_path, capsys):
    out = str(tmp_path / "best.npz")
    rc = main(["plan", "--g", "100", "--ra", "0.25", "--eps", "0.03", "--variants", "metropolis-T1",
                   "--precisions", "f64", "--pilot-seconds", "0.8", "--chains", "512", "--run", "--out", out,
                   "--json", "--quiet", "--estimator", "expected"])
    assert rc == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    ran = lines[-1]
    assert ran["run"] and ran["variant"] == "metropolis-T1" and ran["stopped"] == "target"
    assert ran["estimator"] == "expected" and all(r["estimator"] == "expected" for r in lines[:-1])
    assert ran["eps_mcse"] <= 0.03 and ran["measured_seconds"] > 0 and ran["ratio"] > 0
    from lrt_cl.mcmc.run import load_run
    rec = load_run(out)
    # the expected-value histogram's MCSE stopped the run
    assert str(rec["stopped"]) == "target" and float(rec["eps_mcse_expected"]) <= 0.03
    assert rec["config"]["estimator"] == "expected"


def test_plan_pilots_each_step_scale_and_delta_max(queue):
    """--step-scales and --delta-maxes: a pilot per multiple of the variant's time step (dt of
    metropolis and metropolis-T1, dt_max of nodiv) and, with the preconditioner, per delta_max
    (T = 1 once, at the default), each row naming the step and delta_max it ran at."""
    sc = Scene.cell(100.0, 0.25)
    rows = plan(sc, 0.01, variants=["metropolis", "metropolis-T1", "nodiv"], precisions=["f64"], pilot_seconds=0.3,
                chains=512, queue=queue, step_scales=(1.0, 0.25), delta_maxes=(0.5, 2.0))
    keys = sorted((r["variant"], r["step_scale"], r["delta_max"]) for r in rows)
    assert keys == sorted([(v, x, d) for v in ("metropolis", "nodiv") for x in (1.0, 0.25) for d in (0.5, 2.0)]
                          + [("metropolis-T1", x, 0.5) for x in (1.0, 0.25)])
    step = {(r["variant"], r["step_scale"], r["delta_max"]): r["time_step"] for r in rows}
    acc = {(r["variant"], r["step_scale"], r["delta_max"]): r["acceptance"] for r in rows}
    assert step[("nodiv", 1.0, 0.5)] == pytest.approx(0.3)            # method.md 8's dt_max
    for v, d in (("metropolis", 0.5), ("metropolis", 2.0), ("metropolis-T1", 0.5), ("nodiv", 2.0)):
        assert step[(v, 0.25, d)] == pytest.approx(0.25 * step[(v, 1.0, d)], rel=1e-6)
        assert acc[(v, 0.25, d)] > acc[(v, 1.0, d)]                    # a smaller step accepts more
    # a larger delta_max (a weaker regularisation) takes larger steps where G is flat: fewer accepted
    assert acc[("nodiv", 1.0, 2.0)] < acc[("nodiv", 1.0, 0.5)]
    for kw in (dict(step_scales=()), dict(step_scales=(0.5, -1.0)), dict(delta_maxes=(float("nan"),))):
        with pytest.raises(ValueError, match="step_scales|delta_maxes"):
            plan(sc, 0.01, **kw)


def test_run_spec_step_scale_multiplies_the_resolved_time_step():
    from lrt_cl.core.step_params import StepParams
    from lrt_cl.mcmc.run_config import RunSpec
    from lrt_cl.mcmc.tuning import scale_time_step
    sc = Scene.cell(100.0, 0.25)
    p = StepParams.defaults(sc, "f64")
    fixed, adaptive = get_variant("metropolis"), get_variant("nodiv")
    assert scale_time_step(fixed, p, 0.5).dt_fixed == 0.5 * p.dt_fixed
    assert scale_time_step(fixed, p, 0.5).dt_max == p.dt_max
    assert scale_time_step(adaptive, p, 0.5).dt_max == 0.5 * p.dt_max
    assert scale_time_step(adaptive, p, 0.5).dt_fixed == p.dt_fixed
    for bad in (0, -1, float("inf")):
        with pytest.raises(ValueError, match="step_scale"):
            RunSpec("nodiv", sc, step_scale=bad)


@pytest.mark.parametrize("args, needle", [(["--eps", "0"], "eps"), (["--eps", "1.5"], "below 1"),
                                          (["--eps", "0.01", "--step-scales", "1,0"], "positive"),
                                          (["--eps", "0.01", "--delta-maxes", "x"], "number"),
                                          (["--eps", "0.01", "--run"], "--out"),
                                          (["--eps", "0.01", "--out", "x.npz"], "--run only"),
                                          (["--eps", "0.01", "--precisions", "f16"], "precision")])
def test_plan_bad_input_is_refused(args, needle, capsys):
    try:
        rc = main(["plan", "--g", "100", "--ra", "0.25", *args])
    except SystemExit as e:          # argparse's refusal
        rc = e.code
    assert rc == 2 and needle in capsys.readouterr().err


def test_bench_rows_of_the_time_to_eps(queue):
    from lrt_cl.study.bench import run_bench
    rows = run_bench(variants=["metropolis-T1", "nomala-T1"], precisions=("f64",), chains=256, steps=2, repeats=2,
                     numpy_peer=False, jax_peer=False, emit=lambda r: None, min_batch_s=0, time_to_eps=0.01,
                     pilot_seconds=0.5)
    timed = [r for r in rows if r.get("time_to_eps")]
    assert [r["variant"] for r in timed] == ["metropolis-T1"]          # Hastings variants only
    r = timed[0]
    assert r["eps"] == 0.01 and r["predicted_seconds"] == pytest.approx(r["eps2_seconds"] / 1e-4)
    assert r["pilot_seconds"] >= 0.5 and r["device"] == rows[0]["device"]
