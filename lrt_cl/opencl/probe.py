"""The width of each wide program on a device: chosen by trying it, never by the device's type.

The split step's kernels (kernels/entry/step_split.cl), the walk kernel (walk.cl), the reference
sampler (reference.cl) and the quadrature (quadrature.cl) are written for LRT_WIDTH chains or
samples per work-item (kernels/lib/real.h): 16 or 8 lanes are vector code by construction (rule V4
of docs/performance.md), 1 is one lane per work-item.  Which widths a device's compiler builds,
and builds right, is a property of the compiler and the program, not of the device type: the
pip PoCL's generic CPU target builds 16-lane float64 kernels on one CPU and aborts on another,
and Oclgrind evaluates 16-lane compares wrongly.  So a width is used only where it was tried:

* A child process per width of CANDIDATES builds the program at that width, runs a fixed
  workload on it (`WORKLOADS`) and saves every output buffer; width 1's child first, then
  the others side by side, then they time the workload one at a time.
* A width is kept where its child finished and its outputs equal width 1's bit for bit; each
  kept width then times the family's work at a run's size (the timer of its `WORKLOADS`: for
  the chains, a run's 16384 chains in the bench's cell, where the compared workload's 1024
  chains rank the widths otherwise: docs/performance.md, "The default device and the width
  of each program"), and the widest kept width within TIME_MARGIN of the fastest is taken.
  Each rate (work per second) is in the verdict, and lrt_cl.programs.device_choice ranks the devices
  by it.  A simulator times nothing and takes the widest kept width.  A child that dies (a
  signal, LLVM's abort), fails an OpenCL call or exceeds PROBE_TIMEOUT_S fails that width
  alone; one whose timing does not end leaves the verdict uncached.
* A program whose width 1 fails does not run on the device (`ProgramFails`, a DeviceFault
  naming the reason).

Verdicts are cached in $LRT_CL_CACHE/widths.json (or the file $LRT_CL_WIDTHS) per device
(platform, driver, name), package version, kernel sources, the host code that launches them
and program (family, precision, variant, walk, constraint layout); not the scene's constants,
which change no branch of the code.  What is no verdict on the device is not cached: a child
killed from outside (SIGKILL of the OOM killer, SIGTERM), one past its time budget (a loaded
machine, a simulator), one whose error was not OpenCL's; that run does without the width.
``LRT_CL_PROBE=0`` skips the probes: every wide program takes width 1 (correct everywhere
width 1 is, and slow on CPUs).
"""
from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import tempfile
import time
import warnings

import numpy as np

from lrt_cl.core.build_switches import WIDTHS
from lrt_cl.core.cache import cache_dir, code_digest, device_key, key_lock, read_json, remove_json, update_json
from lrt_cl.core.child_process import exit_reason, module_command
from lrt_cl.core.errors import ProgramFails
from lrt_cl.core.version import __version__
from lrt_cl.opencl.devices import is_simulator, queue_device_info
from lrt_cl.opencl.kernel_sources import sources_hash

ENV_PROBE = "LRT_CL_PROBE"
#: the widths a wide program is tried at (1 is the reference)
CANDIDATES = (1,) + tuple(sorted((w for w in WIDTHS if w != 1), reverse=True))
#: seconds one child may take for its widths (a failing 16-lane build of the pip PoCL takes
#: 1.5-3 minutes to crash; a passing full f64 build about 10-30 s)
PROBE_TIMEOUT_S = 300
#: seconds each kept width's child may take to time its workload, after the builds
TIMING_TIMEOUT_S = 60
#: the module each width's child process runs (its main: probe_child._child)
CHILD_MODULE = "lrt_cl.opencl.probe_child"
#: the exit status of a probe child whose OpenCL calls failed (a verdict on the device)
DEVICE_EXIT = 4
#: the signals of a crash in the driver or compiler (a verdict); others come from outside
CRASH_SIGNALS = (signal.SIGSEGV, signal.SIGBUS, signal.SIGILL, signal.SIGFPE, signal.SIGABRT)


@dataclasses.dataclass(frozen=True)
class Program:
    """A wide program, as the width probe keys it: `family` is "chains" (the split step of
    `variant`, with `walk` its walk kernel; `scalar_constraints` its other constraint layout),
    "reference" or "quadrature".  The diagnostic builds of a variant (a broken control's term
    left out, drop_det_m) take the verdict of the variant's own program: they remove one term
    of the same code, and a probe of each would cost the test suite a dozen probes."""
    family: str
    precision: str = "f64"
    variant: str | None = None
    scalar_constraints: bool = False
    walk: bool = False
    div_precision: str | None = None      # variants.StepBuild.div_precision

    def label(self) -> str:
        what = self.family if self.variant is None else f"{self.variant} ({'walk' if self.walk else 'split step'})"
        div = f" [divergence term {self.div_precision}]" if self.div_precision not in (None, self.precision) else ""
        return f"{what} {self.precision}" + (" [scalar constraints]" if self.scalar_constraints else "") + div


@dataclasses.dataclass(frozen=True)
class Verdict:
    """What the probe found: the width taken, and per width tried "ok" with the seconds of one
    run of its timed work and its rate (work per second; None where it was not timed), or the
    reason it failed."""
    width: int
    tried: dict

    @property
    def runs(self) -> bool:
        return self.width > 0


#: the verdicts' file, where it is not $LRT_CL_CACHE/widths.json
ENV_CACHE_FILE = "LRT_CL_WIDTHS"


def cache_file() -> str:
    return os.environ.get(ENV_CACHE_FILE) or os.path.join(cache_dir(), "widths.json")


#: per family, the host code whose text decides a verdict besides the kernels (core.cache.code_digest):
#: the workloads that are compared and timed, and the code that launches the family's kernels.  The
#: engine's own code is not in it: what of it decides a verdict (the widths tried, the margin, the
#: comparison) is RULE_CODE's, so that a reworded message leaves every verdict valid
FAMILY_CODE = {
    "chains": ("lrt_cl.mcmc.probe_workloads", "lrt_cl.programs.chains", "lrt_cl.programs.schedules",
               "lrt_cl.programs.layout", "lrt_cl.core.variants"),
    "reference": ("lrt_cl.mcmc.probe_workloads", "lrt_cl.programs.lobe_sampler"),
    "quadrature": ("lrt_cl.mcmc.probe_workloads", "lrt_cl.programs.integrand", "lrt_cl.references.quadrature"),
}
#: the engine's code that decides a verdict: the comparison of the widths' outputs, which failures
#: are verdicts on the device, which widths are timed and how, and the choice among the kept widths
RULE_CODE = tuple(f"lrt_cl.opencl.probe:{name}" for name in (
    "_fastest", "_differs", "_same_bits", "is_verdict_exit", "CRASH_SIGNALS", "DEVICE_EXIT", "is_timed")) + tuple(
    f"lrt_cl.opencl.probe_child:{name}" for name in (
        "DEVICE_ERRORS", "is_device_verdict", "_best_seconds", "MIN_REPEAT_S", "TIMED_REPEATS"))


def probe_key(device, program: Program) -> str:
    rule = dict(candidates=CANDIDATES, time_margin=TIME_MARGIN, code=code_digest(*RULE_CODE))
    return json.dumps(dict(device_key(device), version=__version__, kernels=sources_hash(),
                           host=code_digest(*FAMILY_CODE[program.family]), rule=rule,
                           **dataclasses.asdict(program)), sort_keys=True)


def _read_cache() -> dict:
    return read_json(cache_file())


def forget(device) -> int:
    """Drop every cached verdict on `device` (its platform, device and driver, under any
    build environment, of any version of the sources): `lrt-cl devices --recheck`.
    Returns how many were dropped."""
    mine = {k: v for k, v in device_key(device).items() if k != "build_env"}

    def of_device(key: str) -> bool:
        try:
            fields = json.loads(key)
        except ValueError:
            return False
        return isinstance(fields, dict) and all(fields.get(k) == v for k, v in mine.items())
    return remove_json(cache_file(), of_device)


def _write_cache(key: str, entry: dict) -> None:
    """Add one verdict (lrt-cl devices --check and the test suite's workers write the same file)."""
    update_json(cache_file(), key, entry)


def device_spec(device) -> str:
    """The "P:D" spec of a device, for the child process."""
    info = queue_device_info(device)
    if info.platform_index < 0:
        raise LookupError(f"device {device.name} not found among the platforms")
    return info.spec


def _cached(device, program: Program) -> Verdict | None:
    hit = _read_cache().get(probe_key(device, program))
    if isinstance(hit, dict) and isinstance(hit.get("width"), int) and isinstance(hit.get("tried"), dict):
        return Verdict(hit["width"], hit["tried"])
    return None


def probe(device, program: Program) -> Verdict:
    """The verdict on `program` at every candidate width on `device`: from the cache, else
    tried in child processes (and cached where it is a verdict)."""
    if os.environ.get(ENV_PROBE, "1") == "0":
        return Verdict(1, {"1": dict(ok=True, seconds=0.0, reason="not probed (LRT_CL_PROBE=0)")})
    hit = _cached(device, program)
    if hit is not None:
        return hit
    with _probing(device, program):
        # another process (a test worker, a second run) may have probed it while this one waited
        hit = _cached(device, program)
        return hit if hit is not None else _probe_now(device, program)


def _probing(device, program: Program):
    """Held while `program` is probed on `device`: one process probes it, the others wait
    for its verdict (each probe is 3 builds of the program, minutes on a cold cache)."""
    return key_lock(f"{cache_file()}.locks", probe_key(device, program))


def _probe_now(device, program: Program) -> Verdict:
    tried, outputs, cacheable = {}, {}, True
    with tempfile.TemporaryDirectory(prefix="lrt_cl_widths.") as tmp:
        for w, (timing, reason, verdict) in _run_children(tmp, device, program, CANDIDATES).items():
            if reason is None:
                seconds, units = timing["seconds"], timing["units"]
                tried[str(w)] = dict(ok=True, seconds=seconds,
                                     rate=units / seconds if 0 < seconds < float("inf") else None)
                # a timing that did not end (a loaded machine, an error in the run-size set-up) is
                # no verdict: probed again next time
                cacheable &= seconds < float("inf")
                outputs[w] = _load_outputs(tmp, w)
            else:
                tried[str(w)] = dict(ok=False, reason=reason)
                cacheable &= verdict
    if 1 in outputs:
        for w in [w for w in outputs if w != 1]:
            diff = _differs(outputs[w], outputs[1])
            if diff:
                tried[str(w)] = dict(ok=False, reason=f"differs from width 1 in {', '.join(diff)}")
                del outputs[w]
        width = _fastest({w: tried[str(w)]["seconds"] for w in outputs})
    else:
        width = 0
    verdict = Verdict(width, tried)
    if cacheable:
        try:
            _write_cache(probe_key(device, program), dict(width=width, tried=tried))
        except OSError as e:         # a cache that cannot be written: probed again next time
            warnings.warn(f"the width verdict of {program.label()} was not cached: {e}", RuntimeWarning,
                          stacklevel=3)
    wrong = {w: t["reason"] for w, t in tried.items() if not t["ok"] and w != "1"}
    if wrong and width > 0:
        warnings.warn(f"{program.label()} on {device.name.strip()}: width {', '.join(wrong)} not used "
                      f"({'; '.join(f'{w}: {r}' for w, r in wrong.items())}); width {width} taken",
                      RuntimeWarning, stacklevel=4)
    return verdict


#: a wider width is taken unless a narrower one is this much faster (the widths give the same
#: chains; timed at a run's size, a width's best of TIMED_REPEATS varies by a few per cent)
TIME_MARGIN = 0.05


def _fastest(seconds: dict) -> int:
    """The widest width whose time is within TIME_MARGIN of the fastest."""
    best = min(seconds.values())
    return max(w for w, t in seconds.items() if t <= best * (1 + TIME_MARGIN))


def _load_outputs(tmp: str, w: int) -> dict:
    with np.load(os.path.join(tmp, f"w{w}.npz")) as f:
        return {k: f[k] for k in f.files}


def _differs(outputs: dict, reference: dict) -> list:
    """The outputs that are not bit for bit the reference's."""
    return [k for k in reference if k not in outputs or not _same_bits(outputs[k], reference[k])]


def _same_outputs(tmp: str, w: int, reference: int) -> bool:
    return not _differs(_load_outputs(tmp, w), _load_outputs(tmp, reference))


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _run_children(tmp: str, device, program: Program, widths) -> dict:
    """One child per width: width 1's first, alone (it builds the programs that do not depend
    on the width, which the driver's cache then gives the others), then the others side by
    side, each with PROBE_TIMEOUT_S to build and run; then the widths that gave width 1's
    outputs time their work one at a time (TIMING_TIMEOUT_S each), so that no timing shares
    the cores.  Returns per width tried ({seconds, units}, None, True) -- inf seconds where its
    timing did not end -- or (None, reason, whether the reason is a verdict).  Where width 1
    fails, the others are not tried."""
    with open(os.path.join(tmp, "args.json"), "w") as f:
        json.dump(dict(device=device_spec(device), device_key=device_key(device),
                       program=dataclasses.asdict(program)), f)
    env = dict(os.environ, **{ENV_PROBE: "0"})
    procs, deadlines, timed_out = {}, {}, set()

    def start(w):
        with open(os.path.join(tmp, f"w{w}.err"), "w") as err:
            procs[w] = subprocess.Popen(module_command(CHILD_MODULE, tmp, w), env=env,
                                        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err)
        deadlines[w] = time.monotonic() + PROBE_TIMEOUT_S

    def mark(w, what):
        return os.path.exists(os.path.join(tmp, f"w{w}.{what}"))

    def wait_for(w, what):
        """Until the child marks `what` or exits; past its deadline it is killed."""
        while not mark(w, what) and procs[w].poll() is None:
            if time.monotonic() > deadlines[w]:
                timed_out.add(w)
                procs[w].kill()
                break
            time.sleep(0.02)
    try:
        first, rest = widths[0], list(widths[1:])
        start(first)
        wait_for(first, "ready")
        if mark(first, "ready"):
            for w in rest:
                start(w)
            for w in rest:
                wait_for(w, "ready")
        # the widths whose outputs equal width 1's are timed (the device's rate, device_choice.measured_speed,
        # is the taken one's), but not on a simulator: hundreds of times slower, and no speed of a
        # device; there the widest kept width is taken
        ready = [w for w in procs if mark(w, "ready") and w not in timed_out]
        kept = [w for w in ready if w == first or _same_outputs(tmp, w, first)]
        simulated = is_simulator(queue_device_info(device))
        for w in ready:
            timed = is_timed(w in kept, simulated)
            deadlines[w] = time.monotonic() + TIMING_TIMEOUT_S
            open(os.path.join(tmp, f"w{w}.{'go' if timed else 'skip'}"), "w").close()
            wait_for(w, "done")
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.wait()
    return {w: _outcome(tmp, w, p.returncode, w in timed_out) for w, p in procs.items()}


def _outcome(tmp: str, w: int, rc: int, timed_out: bool) -> tuple:
    """What width w's child left: ({seconds, units}, None, True) where it ran its workload
    (inf seconds where its timing did not end), else (None, its reason, whether the reason is
    a verdict on the device)."""
    def mark(what):
        return os.path.exists(os.path.join(tmp, f"w{w}.{what}"))
    if mark("ready") and (mark("done") or timed_out):
        timing = dict(seconds=float("inf"), units=0)
        if mark("done"):
            with open(os.path.join(tmp, f"w{w}.done")) as f:
                timing = json.load(f)
        return timing, None, True
    with open(os.path.join(tmp, f"w{w}.err"), errors="replace") as f:
        lines = [x.strip() for x in f.read().splitlines() if x.strip()]
    # the child's own line where it wrote one (an OpenCL error: the compiler's line whole),
    # else the last line that says what went wrong (LLVM's abort, a Python exception)
    reason_file = os.path.join(tmp, f"w{w}.reason")
    if os.path.exists(reason_file):
        with open(reason_file, errors="replace") as f:
            last = f.read().strip()
    else:
        last = next((x for x in reversed(lines) if "error" in x.lower()), lines[-1] if lines else "")[:200]
    if timed_out:
        # slow is not wrong: no verdict (a loaded machine, a simulator)
        return None, f"no result within {PROBE_TIMEOUT_S} s", False
    return None, exit_reason(rc, last), is_verdict_exit(rc)


def is_verdict_exit(rc: int) -> bool:
    """Whether a child's exit is a verdict on the device: a crash in the driver or compiler, or
    the child's own OpenCL error (DEVICE_EXIT); any other exit is the host's or the machine's."""
    return signal.Signals(-rc) in CRASH_SIGNALS if rc < 0 else rc == DEVICE_EXIT


def is_timed(kept: bool, simulated: bool) -> bool:
    """Whether a width is timed: every kept width, but not on a simulator (hundreds of times
    slower, and no speed of a device), where the widest kept width is taken."""
    return kept and not simulated


# -- what the rest of the package asks ----------------------------------------------------------
def width_for(device, program: Program, divides: int | None = None) -> int:
    """The width to build `program` at: the probe's choice, or where it does not divide
    `divides` (the chain count), the fastest kept width that does; ProgramFails where none runs."""
    verdict = probe(device, program)
    if not verdict.runs:
        reasons = "; ".join(f"width {w}: {t.get('reason')}" for w, t in verdict.tried.items() if not t["ok"])
        cached = _cached(device, program) is not None
        raise ProgramFails(f"{program.label()} does not run on {device.name.strip()} ({reasons})"
                           + (f"; the verdict is cached in {cache_file()}" if cached else ""))
    if divides is None or divides % verdict.width == 0:
        return verdict.width
    return _fastest({int(w): t["seconds"] for w, t in verdict.tried.items() if t.get("ok") and divides % int(w) == 0})


def health(device) -> str | None:
    """None where the device runs a wide program (the reference sampler in float32, which
    every device has) at some width, else the one-line reason it does not."""
    verdict = probe(device, Program("reference", "f32"))
    if verdict.runs:
        return None
    return "; ".join(f"width {w}: {t.get('reason')}" for w, t in verdict.tried.items() if not t["ok"])
