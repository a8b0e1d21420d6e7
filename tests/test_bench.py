"""`lrt-cl bench` rows: the fields the performance issue asks for, and the
layout they describe (no timing is asserted: speed targets live in the
benchmark, docs/performance.md)."""
from lrt_cl.core.build_switches import WIDTHS
from lrt_cl.study.bench import run_bench

KEYS = {"variant", "precision", "device", "steps_per_s", "min", "max", "gflops", "peak_gflops", "layout",
        "width", "peak_width", "steps_per_batch"}


def test_bench_rows_carry_the_documented_fields(queue):
    # min_batch_s=0: every row times the same steps, so that the layouts' statistics can be compared
    rows = run_bench(variants=["metropolis-T1", "metropolis"], precisions=("f64",), chains=1024, steps=2, repeats=2,
                     layouts=("fused", "split", "walk"), emit=lambda r: None, min_batch_s=0, jax_peer=False)
    fused, split, walk, fused_m, split_m, walk_m, peer = rows     # metropolis walks too (no divergence term)
    for r in (fused, split, walk, fused_m, split_m, walk_m):
        assert KEYS <= set(r)
        assert r["min"] <= r["steps_per_s"] <= r["max"] and r["steps_per_s"] > 0
        assert 0 < r["gflops"] < r["peak_gflops"]
        assert r["peak_width"] in WIDTHS
        assert r["steal"] is None or 0 <= r["steal"] <= 1
        assert r["steps_per_batch"] == 2
    assert (fused["layout"], fused["width"]) == ("fused", 1)
    # the widths the probe chose on this device (lrt_cl/opencl/probe.py)
    from lrt_cl.core.variants import StepBuild, get_variant
    from lrt_cl.opencl.probe import width_for
    from lrt_cl.programs.layout import chains_program

    def chosen(walk, name="metropolis-T1"):
        return width_for(queue.device, chains_program(StepBuild(get_variant(name)), walk=walk), divides=1024)
    assert (split["layout"], split["width"]) == ("split", chosen(False))
    assert (walk["layout"], walk["width"], split_m["layout"]) == ("walk", chosen(True), "split")
    assert (walk_m["layout"], walk_m["width"]) == ("walk", chosen(True, "metropolis"))
    # the same chains in every layout (tests/test_chains.py checks them bit for bit)
    assert fused["acceptance"] == split["acceptance"] == walk["acceptance"]
    assert fused_m["acceptance"] == split_m["acceptance"] == walk_m["acceptance"]
    assert peer["peer"] == "numpy" and peer["variant"] == "metropolis" and peer["steps_per_s"] > 0


def test_bench_reference_rows(queue):
    from lrt_cl.core.scene import Scene
    from lrt_cl.study.bench import bench_mc_reference
    sc = Scene.cell(100.0, 0.025)
    for binning in ("device", "host"):
        r = bench_mc_reference(queue, sc, "f64", binning, repeats=2, samples=1 << 18)
        assert r["reference"] == "mc" and r["binning"] == binning and r["samples"] == 1 << 18
        assert 0 < r["min"] <= r["samples_per_s"] <= r["max"]
