"""lrt-cl run: the chains of one variant in one scene, recorded to a file."""
from __future__ import annotations

import sys

from lrt_cl.core.errors import UsageError
from lrt_cl.core.results_io import check_writable
from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import KAPPA
from lrt_cl.mcmc.run import RunSession, save_run
from lrt_cl.mcmc.run_config import DEFAULT_CHAINS, RunSpec, check_time_step_options
from lrt_cl.mcmc.start import resolve_start, save_states
from lrt_cl.programs.device_choice import get_queue
from lrt_cl.references.methods import reference
from lrt_cl.references.store import describe_reference, load_reference


def main(a) -> None:
    check_time_step_options(a.variant, dt=a.dt, dt_max=a.dt_max, kappa=a.kappa)
    if a.steps is None and a.seconds is None and a.target_mcse is None:
        raise UsageError("give --steps N, --seconds S or --target-mcse E (any of them: whichever ends first)")
    check_writable(a.out)
    if a.save_states:
        check_writable(a.save_states)
    _, given, _ = resolve_start(a.start)     # a bad start file is refused before any work
    scene = Scene.cell(a.g, a.ra)
    queue = get_queue(a.device)             # an unknown device is refused before any note or work
    chains = a.chains or (DEFAULT_CHAINS if given is None else len(given))
    if a.steps is not None and a.steps % chains:
        print(f"lrt-cl: note: --steps {a.steps} is not a multiple of {chains} chains; running "
              f"{-(-a.steps // chains) * chains} steps ({-(-a.steps // chains)} per chain)", file=sys.stderr)
    if a.reference:
        ref = load_reference(a.reference)
        print(f"lrt-cl: reference {a.reference}: {describe_reference(ref)}", file=sys.stderr)
    else:
        ref = reference(scene=scene, queue=queue, progress=None if not a.quiet else False)
        print(f"lrt-cl: no --reference given: using the quadrature reference of {scene.label()} "
              f"({describe_reference(ref)}; computed once, cached)", file=sys.stderr)
    spec = RunSpec(a.variant, scene, a.steps, seconds=a.seconds, target_mcse=a.target_mcse, chains=chains,
                   seed=a.seed, precision=a.precision, start=a.start, dt=a.dt, dt_max=a.dt_max,
                   kappa=KAPPA if a.kappa is None else a.kappa, estimator=a.estimator)
    session = RunSession.new(spec, reference=ref, queue=queue)
    session.advance(progress=None if not a.quiet else False)
    rec = session.record()
    save_run(a.out, rec)
    if a.save_states:
        save_states(a.save_states, session.ens.states(), session.state_source())
    print(f"{a.variant.name} g={a.g:g} ra={a.ra:g}: {int(rec['steps']):.3g} steps in {float(rec['seconds']):.1f} s "
          f"({float(rec['steps_per_s']):.3g} steps/s), acceptance {float(rec['acceptance']):.3f}, "
          f"eps {float(rec['eps']):.3g}, mcse estimate {float(rec['eps_mcse']):.3g} (expected values: eps "
          f"{float(rec['eps_expected']):.3g}, mcse {float(rec['eps_mcse_expected']):.3g}; the run's estimator: "
          f"{rec['estimator']}), stopped by "
          f"{rec['stopped']} -> {a.out}" + (f", states -> {a.save_states}" if a.save_states else ""))
