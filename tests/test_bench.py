"""`lrt-cl bench` rows: the fields the performance issue asks for, and the
layout they describe (no timing is asserted: speed targets live in the
benchmark, docs/performance.md)."""
import pyopencl as cl

from lrt_cl.bench import PEAK_WIDTHS, run_bench

KEYS = {"variant", "precision", "device", "steps_per_s", "min", "max", "gflops", "peak_gflops", "layout",
        "width", "gflops_executed", "peak_width"}


def test_bench_rows_carry_the_documented_fields(queue):
    rows = run_bench(variants=["metropolis-T1"], precisions=("f64",), chains=1024, steps=2, repeats=2,
                     layouts=("fused", "split"), emit=lambda r: None)
    fused, split, peer = rows
    for r in (fused, split):
        assert KEYS <= set(r)
        assert r["min"] <= r["steps_per_s"] <= r["max"] and r["steps_per_s"] > 0
        assert 0 < r["gflops"] <= r["gflops_executed"] and r["peak_gflops"] > 0
        assert r["peak_width"] in PEAK_WIDTHS
        assert r["steal"] is None or 0 <= r["steal"] <= 1
    assert (fused["layout"], fused["width"]) == ("fused", 1)
    cpu = bool(queue.device.type & cl.device_type.CPU)
    assert (split["layout"], split["width"]) == ("split", 16 if cpu else 1)
    # the same chains in both layouts (tests/test_chains.py checks them bit for bit)
    assert fused["acceptance"] == split["acceptance"]
    assert peer["peer"] == "numpy" and peer["variant"] == "metropolis" and peer["steps_per_s"] > 0
