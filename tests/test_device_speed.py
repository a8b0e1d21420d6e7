"""The default device: of the best kind, the fastest by its measured speed (lrt_cl.device_speed)."""
import dataclasses
import re

import pytest

from lrt_cl import device, device_speed
from lrt_cl.device import list_devices


class _Device:
    """What _best and device_speed read of a cl.Device."""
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
            return None if rate is None else device_speed.Speed(rate, "full f64 (split step)", 8)
        monkeypatch.setattr(device, "unusable", lambda i, d: None)
        monkeypatch.setattr(device_speed, "measured_speed", measured)
        monkeypatch.setattr(device, "_DEFAULTS", {})
        pairs = [(dataclasses.replace(info, platform_index=d.int_ptr, kind=kind, platform_version=version), d)
                 for d, kind, version in devices]
        return device._best(pairs).int_ptr, sorted(set(asked))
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


def test_devices_stars_the_fastest_device_it_lists(capsys):
    """On this machine: `lrt-cl devices` shows each usable device's measured speed, and the
    star is on the fastest of the starred device's kind."""
    from lrt_cl import cli
    assert cli.main(["devices"]) == 0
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
    star = starred[0]
    rivals = [r["speed"] for r in rows if r["kind"] == star["kind"] and r["speed"] is not None]
    assert star["speed"] is not None, out
    assert star["speed"] == max(rivals), out


def test_bench_on_every_device_takes_those_that_run_the_kernels():
    """`lrt-cl bench --device all` benches each device that runs the kernels and says why it
    skips the others (a simulator, a device that builds nothing), instead of failing on them."""
    import warnings

    from conftest import excluded_devices

    from lrt_cl.bench import run_bench
    from lrt_cl.device import is_simulator, unusable
    runs = [i.label for i, d in list_devices() if unusable(i, d) is None]
    skipped = [i.label for i, d in list_devices() if is_simulator(i)] + [label for _, label, _ in excluded_devices()]
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        rows = run_bench(variants=["metropolis-T1"], precisions=["f32"], devices="all", chains=256, steps=2,
                         repeats=1, numpy_peer=False, jax_peer=False, emit=lambda r: None, progress=False)
    assert sorted({r["device"] for r in rows}) == sorted(runs)
    text = " ".join(str(w.message) for w in said)
    assert all(f"({label}) skipped" in text for label in skipped), text
