"""The default device: of the best kind, the fastest by its measured speed (lrt_cl.programs.device_choice)."""
import dataclasses
import re

import pytest

from lrt_cl.opencl.devices import list_devices
from lrt_cl.programs import device_choice


class _Device:
    """What _best and measured_speed read of a cl.Device."""
    def __init__(self, ptr: int, fp64: bool = True):
        self.int_ptr = ptr
        self.double_fp_config = 1 if fp64 else 0


@pytest.fixture
def ranked(monkeypatch):
    """rank(devices, speeds): _best over fake devices, every one usable, each measured at
    speeds[ptr] (None: not measured); returns (the chosen pointer, the precisions asked)."""
    info = list_devices()[0][0]
    asked = []

    def rank(devices, speeds):
        def measured(dev, precision):
            asked.append(precision)
            rate = speeds[dev.int_ptr]
            return None if rate is None else device_choice.Speed(rate, "full f64 (split step)", 8)
        monkeypatch.setattr(device_choice, "unusable", lambda i, d: None)
        monkeypatch.setattr(device_choice, "measured_speed", measured)
        monkeypatch.setattr(device_choice, "_DEFAULTS", {})
        pairs = [(dataclasses.replace(info, platform_index=d.int_ptr, kind=kind, platform_version=version), d)
                 for d, kind, version in devices]
        return device_choice._best(pairs).int_ptr, sorted(set(asked))
    return rank


def test_the_fastest_cpu_is_the_default_whatever_its_name(ranked):
    pocl31, intel, pocl30 = _Device(1), _Device(2), _Device(3)
    cpus = [(pocl31, "CPU", "OpenCL 3.0 PoCL 3.1"), (intel, "CPU", "OpenCL 3.1 LINUX"),
            (pocl30, "CPU", "OpenCL 3.0 PoCL 3.0")]
    # by name alone the newest PoCL would be taken: measured, the fastest is
    assert ranked(cpus, {1: 5e6, 2: 9e6, 3: 7e6}) == (2, ["f64"])
    assert ranked(cpus, {1: 5e6, 2: 4e6, 3: 7e6})[0] == 3
    # a device without a measurement comes after those measured; none measured: by name
    assert ranked(cpus, {1: None, 2: 1e3, 3: None})[0] == 2
    assert ranked(cpus, {1: None, 2: None, 3: None})[0] == 1


def test_a_gpu_comes_first_and_one_device_is_not_measured(ranked):
    gpu, cpu = _Device(1), _Device(2)
    pair = [(gpu, "GPU", "OpenCL 3.0 CUDA"), (cpu, "CPU", "OpenCL 3.0 PoCL 3.1")]
    # the only GPU is taken without a measurement, however fast the CPU would be
    assert ranked(pair, {1: 1e3, 2: 1e9}) == (1, [])


def test_devices_are_ranked_on_the_same_work(ranked):
    """Where one device has no float64, all are ranked in float32."""
    cpus = [(_Device(1), "CPU", "OpenCL 3.0 PoCL 3.1"), (_Device(2, fp64=False), "CPU", "OpenCL 3.0 PoCL 3.0")]
    assert ranked(cpus, {1: 5e6, 2: 6e6}) == (2, ["f32"])


def test_devices_stars_the_fastest_device_it_lists(capsys, monkeypatch):
    """On this machine: `lrt-cl devices` shows the measured speed of each device the default
    is chosen from, and the star is on the fastest."""
    import os

    from lrt_cl.cli.main import main
    if os.environ.get("LRT_CL_PROBE") == "0":
        pytest.skip("LRT_CL_PROBE=0: no speed is measured")
    monkeypatch.delenv("LRT_CL_DEVICE", raising=False)
    monkeypatch.delenv("PYOPENCL_CTX", raising=False)
    if len(device_choice._candidates(list_devices())) < 2:
        pytest.skip("one device to choose from: no speed is asked")
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    rows, current = [], None
    for line in out.splitlines():
        m = re.match(r"([* ]) (\d+:\d+)\s+(\w+)\s", line)
        if m:
            current = dict(star=m.group(1) == "*", spec=m.group(2), kind=m.group(3), speed=None)
            rows.append(current)
        m = re.match(r"\s+speed: ([0-9.e+-]+) chain-steps/s", line)
        if m and current is not None:
            current["speed"] = float(m.group(1))
    starred = [r for r in rows if r["star"]]
    assert len(starred) == 1, out
    speeds = [r["speed"] for r in rows if r["speed"] is not None]
    assert len(speeds) >= 2 and starred[0]["speed"] == max(speeds), out


def test_bench_on_every_device_takes_those_that_run_the_kernels():
    """`lrt-cl bench --device all` benches each device that runs the kernels and says why it
    skips the others (a simulator, a device that builds nothing), instead of failing on them."""
    import warnings

    from conftest import excluded_devices

    from lrt_cl.opencl.devices import is_simulator
    from lrt_cl.programs.device_choice import unusable
    from lrt_cl.study.bench import run_bench
    runs = [i.label for i, d in list_devices() if unusable(i, d) is None]
    skipped = [i.label for i, d in list_devices() if is_simulator(i)] + [label for _, label, _ in excluded_devices()]
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        rows = run_bench(variants=["metropolis-T1"], precisions=["f32"], devices="all", chains=256, steps=2,
                         repeats=1, numpy_peer=False, jax_peer=False, emit=lambda r: None, progress=False)
    assert sorted({r["device"] for r in rows}) == sorted(runs)
    text = " ".join(str(w.message) for w in said)
    assert all(f"({label}) skipped" in text for label in skipped), text


def test_the_speed_is_the_rate_of_the_width_taken_and_none_without_one(monkeypatch):
    """measured_speed reads the rate of the verdict's own width on full's program (all-float32
    where the ranking is in f32); no rate (not timed, LRT_CL_PROBE=0) or no width: None."""
    from lrt_cl.opencl.probe import Verdict
    from lrt_cl.programs import device_choice as choice_mod
    asked = []
    verdicts = {"f64": Verdict(8, {"1": dict(ok=True, seconds=1.0, rate=1e6), "8": dict(ok=True, seconds=0.5, rate=2e6),
                                   "16": dict(ok=True, seconds=0.4, rate=2.5e6)})}
    monkeypatch.setattr(choice_mod, "probe", lambda dev, program: asked.append(program) or verdicts[program.precision])
    dev = _Device(1)
    speed = device_choice.measured_speed(dev, "f64")
    assert (speed.chain_steps_per_s, speed.width) == (2e6, 8)
    assert asked[-1].variant == "full" and asked[-1].precision == "f64" and not asked[-1].walk
    verdicts["f32"] = Verdict(1, {"1": dict(ok=True, seconds=0.0, reason="not probed (LRT_CL_PROBE=0)")})
    assert device_choice.measured_speed(dev, "f32") is None
    assert asked[-1].div_precision == "f32"           # the all-float32 step: a device without float64 runs it
    verdicts["f32"] = Verdict(0, {"1": dict(ok=False, reason="exit 4: no")})
    assert device_choice.measured_speed(dev, "f32") is None
