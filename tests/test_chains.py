"""The Markov chains: chart, proposal symmetry, determinism, stationarity
(method.md 13.1-13.3) and the bias of the unadjusted variants."""

import numpy as np
import pyopencl as cl
import pyopencl.array as cla
import pytest
from conftest import FULL, kept_widths

from lrt_cl.core.buffers import COUNTERS, EV_UNIT, N_FIELDS, N_PROPOSAL_FIELDS, PROPOSAL
from lrt_cl.core.build_switches import WIDTHS
from lrt_cl.core.errors import ChainsError
from lrt_cl.core.precision import real_dtype
from lrt_cl.core.scene import Scene
from lrt_cl.core.variants import BROKEN_TERMS, HASTINGS_VARIANTS, VARIANT_NAMES, StepBuild, get_variant
from lrt_cl.mcmc.run import run
from lrt_cl.mcmc.start import exact_start
from lrt_cl.mcmc.validation import MAX_LAG_AUTOCORRELATION, stationarity_size, stationarity_test
from lrt_cl.opencl.kernel_build import build_program
from lrt_cl.programs import chains as chains_mod
from lrt_cl.programs import layout as layout_mod
from lrt_cl.programs import schedules
from lrt_cl.programs.chains import Chains
from lrt_cl.programs.layout import Layout
from lrt_cl.programs.paths import evaluate_paths
from lrt_cl.references.methods import reference

CELLS = [(100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025)]
#: chains of the stationarity test: 1e5 is the spec's size (make test-full); 4e4 in the
#: default suite, at which every broken control below lies far outside the band
#: 1 +- 5 sqrt(2/dof) ~ 1 +- 0.57 (fewer for the long T = 1 cases: validation.stationarity_size).
STATIONARITY_CHAINS = 100_000 if FULL else 40_000


@pytest.fixture(scope="module")
def cell_data(queue):
    cache = {}

    def get(g, ra):
        if (g, ra) not in cache:
            sc = Scene.cell(g, ra)
            ref = reference(scene=sc, queue=queue)
            states, info = exact_start(queue, sc, STATIONARITY_CHAINS, seed=3)
            cache[(g, ra)] = (sc, ref, states, info)
        return cache[(g, ra)]
    return get


def _ensemble(queue, scene, name, n, seed=5, precision="f64", *, groups=chains_mod.DEFAULT_GROUPS, broken_term=None,
              scalar_constraints=False, dt=None, dt_fixed=None, dt_max=None, kappa=1.0, div_precision=None, **layout):
    """An ensemble of the named variant at fixed time steps (the tests' defaults), `layout`
    the keywords of layout.Layout."""
    v = get_variant(name)
    dt_fixed = dt_fixed if dt_fixed is not None else dt if dt is not None else (0.01 if v.precond else 1e-4)
    build = StepBuild(v, precision, scalar_constraints, broken_term, div_precision=div_precision)
    params = build.default_params(scene, dt_fixed=dt_fixed, kappa=kappa,
                                  dt_max=dt_max if dt_max is not None else (0.3 if v.precond else 1e-4))
    return Chains(queue, scene, build, n, seed, params, groups=groups, layout=Layout(**layout))


def reference_layout(name, precision, div_precision=None) -> tuple:
    """(split, width) of the layout the others are compared with: the fused step, or the split
    step at width 1 where a float32 step takes its divergence term in float64 (split only)."""
    build = StepBuild(get_variant(name), precision, div_precision=div_precision)
    return (True, 1) if build.div_in_f64 else (False, None)


def _chart_roundtrip(queue, sc, states, u, precision="f64"):
    """(u -> X(u) -> u, X(u)) in the chart of each state: kernel chart_roundtrip."""
    n, dtype = len(states), real_dtype(precision)
    prg = build_program(queue.context, sc, precision, "entry/paths.cl")
    d_s, d_u = cla.to_device(queue, states.astype(dtype)), cla.to_device(queue, u.astype(dtype))
    back, mapped = cla.empty(queue, 4 * n, dtype), cla.empty(queue, 6 * n, dtype)
    cl.Kernel(prg, "chart_roundtrip")(queue, (n,), None, d_s.data, d_u.data, back.data, mapped.data)
    return back.get().reshape(n, 4), mapped.get().reshape(n, 6)


def test_chart_roundtrip(queue, rng):
    sc = Scene.cell(100, 0.25)
    states, _ = exact_start(queue, sc, 2000, seed=9)
    u = rng.normal(size=(2000, 4)) * np.exp(rng.uniform(-8, 0, (2000, 1)))
    back, m = _chart_roundtrip(queue, sc, states, u)
    assert np.max(np.abs(back - u) / np.maximum(1, np.abs(u))) < 1e-12
    np.testing.assert_allclose(np.linalg.norm(m[:, :3], axis=1), 1, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(m[:, 3:], axis=1), 1, atol=1e-15)


def _proposal_pairs(queue, sc, ens, rng, n):
    states, _ = exact_start(queue, sc, n, seed=13)
    ens.set_states(states)
    ens.advance(1)
    return states, ens.states()


def test_metropolis_T1_proposal_is_symmetric(queue, rng):
    """The premise of LRT_SYMMETRIC_PROPOSAL (Variant.symmetric_proposal): at T = 1 with fixed
    dt the decision takes ln I(X') - ln I(X) alone, since the kernel's own
    densities q(X -> X') and q(X' -> X) agree."""
    assert [v for v in VARIANT_NAMES if get_variant(v).symmetric_proposal] == ["metropolis-T1"]
    sc = Scene.cell(100, 0.25)
    ens = _ensemble(queue, sc, "metropolis-T1", 4096, dt=3e-3)
    a, b = _proposal_pairs(queue, sc, ens, rng, 4096)
    moved = np.any(a != b, axis=1)
    assert moved.mean() > 0.3
    fwd, rev = ens.probes.proposal_log_q(a[moved], b[moved]), ens.probes.proposal_log_q(b[moved], a[moved])
    assert np.max(np.abs(fwd - rev)) < 1e-9      # q ratio = 1 to rounding (|ln q| ~ 10)
    # the preconditioned proposal is not symmetric: the same check fails there
    ens_t = _ensemble(queue, sc, "metropolis", 4096, dt=0.5)
    fwd, rev = ens_t.probes.proposal_log_q(a[moved], b[moved]), ens_t.probes.proposal_log_q(b[moved], a[moved])
    assert np.median(np.abs(fwd - rev)) > 1e-3


def _far_pairs(queue, rng, sc, n, precision):
    """Pairs (X, X' = X(u)) of valid states X and chart offsets u of 1e-6 to 3 (the far ones
    beyond the proposals' reach), whether X' is a valid path (the decision takes the ratio only
    there), and u."""
    dtype = np.float64 if precision == "f64" else np.float32
    states, _ = exact_start(queue, sc, n, seed=21)
    u = rng.normal(size=(n, 4)) * np.exp(rng.uniform(np.log(1e-6), np.log(3.0), (n, 1)))
    a, b = states.astype(dtype), _chart_roundtrip(queue, sc, states, u, precision)[1]
    ok = evaluate_paths(queue, sc, b, precision)["valid"].astype(bool)
    assert ok.mean() > 0.5
    return a, b, ok, u


def _ratio_tolerance(precision, fwd, rev):
    return (1e-12 if precision == "f64" else 3e-6) * (np.abs(fwd) + np.abs(rev) + 1.0)


@pytest.mark.parametrize("name, precision", [("metropolis-T1", "f64"), ("metropolis", "f64"), ("full", "f64"),
                                             ("full", "f32")])
def test_merged_log_ratio_is_the_two_densities(queue, rng, name, precision):
    """The decision's ln q(X' -> X) - ln q(X -> X') (log_proposal_ratio: the two
    densities' logarithms merged into none to two) against the difference of
    the two densities as log_proposal_density gives them (tests/test_oracle.py
    checks those against the oracle), for far and near pairs: within rounding of
    the densities' size in both precisions; the variants cover T = 1, the
    preconditioner with fixed dt and the adaptive dt with the drift."""
    sc = Scene.cell(100, 0.25)
    a, b, ok, u = _far_pairs(queue, rng, sc, 4000, precision)
    ens = _ensemble(queue, sc, name, 64, precision=precision, dt=0.01 if name != "metropolis-T1" else 3e-3)
    fwd, rev = ens.probes.proposal_log_q(a, b), ens.probes.proposal_log_q(b, a)
    ratio = ens.probes.proposal_log_ratio(a, b)
    assert np.isfinite(fwd[ok]).all() and np.isfinite(rev[ok]).all() and np.isfinite(ratio[ok]).all()
    err = np.abs(ratio - (rev - fwd))[ok]
    tol = _ratio_tolerance(precision, fwd, rev)[ok]
    assert (err <= tol).all(), f"worst {err.max():.3g} at {tol[err.argmax()]:.3g}"
    if name != "metropolis-T1":
        # the check separates: ln det M and the drift make the ratio far from 0 there
        assert np.mean(np.abs(rev - fwd)[ok] > 1e-3) > 0.2
    # (at T = 1 the proposal is symmetric: |ur| = |u| on each sphere of the
    # gnomonic charts, so the Gaussian and the Jacobian terms each vanish to rounding)


RATIO_TERMS = [(t, v) for v in HASTINGS_VARIANTS for t in BROKEN_TERMS if get_variant(v).has_ratio_term(t)]


@pytest.mark.parametrize("term, name", RATIO_TERMS, ids=[f"{t}-{v}" for t, v in RATIO_TERMS])
def test_merged_log_ratio_sees_each_term(queue, rng, term, name):
    """Every term of every variant's ratio matters to the check above: with one term left out
    (the broken controls, variants.BROKEN_TERMS) the merged ratio leaves the correct densities'
    difference by more than the tolerance on at least 5 % of the pairs.  This is where the
    dt term, which the stationarity test cannot see at the default dt_max, is large
    (docs/results-chains.md, "Broken controls")."""
    sc = Scene.cell(100, 0.25)
    a, b, ok, u = _far_pairs(queue, rng, sc, 4000, "f64")
    # dt_max 10 and kappa 0.1, so that the adaptive rule kappa^2 / b^T M b binds and dt varies
    # between X and X' (nograd's drift is small: at kappa = 1 it binds on 2 % of the pairs)
    kw = dict(dt_max=10.0, kappa=0.1)
    good = _ensemble(queue, sc, name, 64, split=False, **kw)       # the probe kernels only
    fwd, rev = good.probes.proposal_log_q(a, b), good.probes.proposal_log_q(b, a)
    broken = _ensemble(queue, sc, name, 64, broken_term=term, split=False, **kw).probes.proposal_log_ratio(a, b)
    seen = (np.abs(broken - (rev - fwd)) > _ratio_tolerance("f64", fwd, rev))[ok]
    assert seen.mean() > 0.05, f"{term} left out of {name}'s ratio differs on {seen.mean():.3f} of the pairs"


def test_chart_jacobians_cancel_in_the_ratio(queue, rng):
    """The merged ratio has no chart-Jacobian term (kernels/chain/decide.h): the charts are gnomonic
    on the spheres of v1 and w, so |u_rev| = |u| on each and ln J(u) - ln J(u_rev) = 0.  The
    densities keep ln J each, and the merged ratio equals their difference
    (test_merged_log_ratio_is_the_two_densities) on pairs where ln J is large: so they cancel."""
    sc = Scene.cell(100, 0.25)
    a, b, ok, u = _far_pairs(queue, rng, sc, 4000, "f64")
    ens = _ensemble(queue, sc, "full", 64)
    fwd, rev, ratio = ens.probes.proposal_log_q(a, b), ens.probes.proposal_log_q(b, a), ens.probes.proposal_log_ratio(a, b)
    log_j = -1.5 * (np.log1p(u[:, 0] ** 2 + u[:, 1] ** 2) + np.log1p(u[:, 2] ** 2 + u[:, 3] ** 2))
    # ln J far above the check's tolerance (~1e-11) on many valid pairs, up to ~0.1 (valid far
    # pairs are rare: most miss the hole)
    assert np.mean(np.abs(log_j[ok]) > 1e-6) > 0.3 and np.abs(log_j[ok]).max() > 0.01
    assert np.abs(ratio - (rev - fwd))[ok].max() < 1e-12 * (1 + np.abs(fwd[ok]) + np.abs(rev[ok])).max()


def test_determinism_batching_and_work_group_size(queue):
    sc = Scene.cell(1e4, 0.025)
    states, _ = exact_start(queue, sc, 2048, seed=4)
    results = []
    for batches, local in (([12], None), ([12], None), ([5, 1, 6], 64), ([3, 9], 16)):
        ens = _ensemble(queue, sc, "full", 2048, seed=77, local_size=local)
        ens.set_states(states)
        for b in batches:
            ens.advance(b)
            ens.flush()
        results.append((ens.counts_by_group.copy(), ens.states(), ens.statistics()))
    for cbg, st, stats in results[1:]:
        np.testing.assert_array_equal(cbg, results[0][0])
        np.testing.assert_array_equal(st, results[0][1])
        assert stats == results[0][2]
    other = _ensemble(queue, sc, "full", 2048, seed=78)
    other.set_states(states)
    other.advance(12)
    assert not np.array_equal(other.flush(), results[0][0])


@pytest.mark.parametrize("variant", ["metropolis-T1", "full"])
def test_histogram_count_forms_agree(queue, variant):
    """count_groups (a work-item per group, CPUs) and count_bins (atomics,
    GPUs) give the same histogram of every group, for groups that do not
    divide the chain count; and the same expected-value histograms
    (count_groups_expected, count_bins_expected), EV_UNIT per chain-step.  Runs
    that start every low word of the expected-value sums PLUS (then MINUS) 5 below
    2^32 must give the same histograms after their carries into the high words."""
    sc = Scene.cell(100.0, 0.25)
    states, _ = exact_start(queue, sc, 1001, seed=6)
    counts, expected = [], []
    preset = 2 ** 32 - 5
    for atomic, sign in ((False, None), (True, None), (False, 0), (True, 0), (False, 1), (True, 1)):
        ens = _ensemble(queue, sc, variant, 1001, seed=8, groups=7, atomic_count=atomic)
        ens.set_states(states)
        pairs = np.zeros((7, 2, sc.bins, 2), np.uint32)     # group, (PLUS, MINUS), bin, (low, high)
        if sign is not None:
            pairs[:, sign, :, 0] = preset
        ens.hist_expected.set(pairs.ravel())
        ens.advance(9)
        counts.append(ens.flush().copy())
        shift = {None: 0, 0: -preset, 1: preset}[sign]
        expected.append((ens.expected_units_by_group.astype(np.int64) + shift).astype(np.uint64))
    for c, e in zip(counts[1:], expected[1:]):
        np.testing.assert_array_equal(c, counts[0])
        np.testing.assert_array_equal(e, expected[0])
    assert counts[0].sum() == 9 * 1001
    assert (counts[0].sum(axis=1) == [9 * len(range(g, 1001, 7)) for g in range(7)]).all()
    np.testing.assert_array_equal(expected[0].sum(axis=1), counts[0].sum(axis=1) * np.uint64(EV_UNIT))
    # a Hastings step that rejects sometimes spreads weight beyond the current states
    assert np.any(expected[0] != counts[0] * np.uint64(EV_UNIT))


@pytest.mark.parametrize("variant", ["nomala", "nomala-T1"])
@pytest.mark.parametrize("layout", [dict(split=False), dict(split=True, walk_steps=1), dict(split=True)],
                         ids=["fused", "split", "split-or-walk"])
def test_unadjusted_expected_values_are_the_current_histogram(queue, variant, layout):
    """The unadjusted rule accepts every valid proposal that is finite (a = 1) and no other
    (a = 0): its expected-value histogram is its current-state histogram, exactly, in every
    layout (the walk kernel's where the variant has no stencil)."""
    sc = Scene.cell(100.0, 0.25)
    states, _ = exact_start(queue, sc, 1024, seed=6)
    ens = _ensemble(queue, sc, variant, 1024, seed=8, groups=8, **layout)
    ens.set_states(states)
    ens.advance(23)
    counts = ens.flush()
    assert ens.statistics()["acceptance"] > 0.3
    np.testing.assert_array_equal(ens.expected_units_by_group, counts * np.uint64(EV_UNIT))


# width 8 is the width-16 code with other vector types: checked on two cases, to spare compile time
@pytest.mark.parametrize("variant, precision, widths", [("metropolis-T1", "f64", (1, 16)),
                                                        ("metropolis", "f64", (1, 16)),
                                                        ("vardt-T1", "f64", (1, 16)),
                                                        ("full", "f64", WIDTHS),
                                                        ("nomala", "f64", (1, 16)),
                                                        ("metropolis", "f32", WIDTHS),
                                                        ("full", "f32", WIDTHS),
                                                        ("full", "f32-all", (1, 16))])
def test_split_step_follows_the_fused_step(queue, variant, precision, widths):
    """kernels/entry/step_split.cl (five launches: the early reject's compaction among them) with its stencil and accept
    kernels (chain/stencil_kernels.h, chain/accept.h) at 1, 8 and 16 chains per work-item,
    against mcmc_step: same random numbers and formulas, so identical chains.  A float32 step
    with its divergence term in float64 (the float64 program's stencil kernel, at each width)
    has no fused step: its widths against width 1; "f32-all" is the all-float32 step."""
    div_precision = "f32" if precision == "f32-all" else None
    precision = precision[:3]
    sc = Scene.cell(100.0, 0.025)
    states, _ = exact_start(queue, sc, 1024, seed=9, precision=precision)
    out = []
    first = reference_layout(variant, precision, div_precision)
    kept = kept_widths(queue, variant, precision, widths, div_precision)
    for split, width in (first,) + tuple((True, w) for w in kept if (True, w) != first):
        ens = _ensemble(queue, sc, variant, 1024, seed=5, precision=precision, split=split, local_size=64,
                        width=width, div_precision=div_precision)
        assert ens.width == (width or 1)
        ens.set_states(states)
        ens.advance(15)
        # per chain as well as pooled: the whole state buffer (caches included), each
        # chain's counters, statistics and last bin (the split step scatters them lane by lane)
        out.append((ens.flush().copy(), ens.states(), ens.statistics(), ens.state.get(), ens.counters.get(),
                    ens.stats.get(), ens.bins.get(), ens.expected_units_by_group.copy()))
    for other in out[1:]:
        for got, want in zip(other[:2] + other[3:], out[0][:2] + out[0][3:]):
            np.testing.assert_array_equal(got, want)
        assert other[2] == out[0][2]
    assert 0.05 < out[0][2]["acceptance"] < 1.0


@pytest.mark.parametrize("variant, precision, width", [("nodiv", "f64", 16), ("full-fixdt", "f32", 16),
                                                       ("metropolis", "f64", 8)])
def test_split_step_runs_of_consecutive_chains(queue, variant, precision, width):
    """Where few proposals are invalid (g = 1e4, r_a = 0.25) most compact blocks are
    consecutive chains, which the split step loads and stores as one vector access
    (real.h lanes_of), and the rest lane by lane, in the same launch: identical chains
    to the fused step.  That both kinds of full block occurred is counted from the
    compaction's order (a run path reading the wrong chains fails the comparison)."""
    if width not in kept_widths(queue, variant, precision):
        pytest.skip(f"width {width} is not kept for {variant} {precision} on this device")
    sc = Scene.cell(1e4, 0.25)
    n = 1024
    states, _ = exact_start(queue, sc, n, seed=9, precision=precision)
    out, runs = [], []
    for split, w in (reference_layout(variant, precision), (True, width)):
        ens = _ensemble(queue, sc, variant, n, seed=5, precision=precision, split=split, local_size=64, width=w)
        ens.set_states(states)
        for _ in range(12):
            ens.advance(1)
            if split:
                order, count = ens.order.get(), int(ens.valid_count.get()[0])
                full = order[:count // width * width].reshape(-1, width)      # the padded last block aside
                runs.append((np.diff(full, axis=1) == 1).all(axis=1).mean())
        out.append((ens.flush().copy(), ens.state.get(), ens.counters.get(), ens.stats.get(), ens.bins.get(),
                    ens.expected_units_by_group.copy()))
    for got, want in zip(out[1], out[0]):
        np.testing.assert_array_equal(got, want)
    assert 0.5 < min(runs) < 1.0


def test_split_step_counts_non_finite_proposals(queue):
    """Chains started at the edges of path space at g = 1e6 (tests/test_edges.py) propose
    some valid paths whose stencil or Hastings ratio is not finite; the split step refuses
    and counts them (C_NAN, in accept_proposals) exactly as the fused step does, and gives
    them no expected-value weight (the same sums in both layouts, and after a step whose
    proposals were all refused or invalid, the current histogram's)."""
    from twin import all_edge_states
    sc = Scene.cell(1e6, 1e-3)
    states = all_edge_states(200, 1e-3, np.random.default_rng(7))
    out = []
    for split in (False, True):
        ens = _ensemble(queue, sc, "full", 2944, seed=5, split=split, local_size=64, dt=0.01, dt_max=0.01)
        used = states[:2944]
        try:
            ens.set_states(used)
        except ChainsError as e:       # the few states whose divergence stencil crosses the cut
            used = np.delete(states, e.chains, axis=0)[:2944]
            ens.set_states(used)
        ens.advance(20)
        ens.flush()
        out.append((ens.statistics(), ens.counters.get(), ens.stats.get(), ens.state.get(),
                    ens.expected_units_by_group.copy()))
    assert out[1][0] == out[0][0]
    for got, want in zip(out[1][1:], out[0][1:]):
        np.testing.assert_array_equal(got, want)
    assert out[0][0]["nan_count"] > 0      # 25 here: the count is exercised
    # step by step, one chain per group: a chain whose step ended in a refusal or an invalid proposal adds
    # its whole step at the bin it stays in
    n = len(used)
    ens = _ensemble(queue, sc, "full", n, seed=5, split=True, groups=n, dt=0.01, dt_max=0.01)
    ens.set_states(used)
    nan_row, invalid_row = COUNTERS.index("NAN"), COUNTERS.index("INVALID")
    refused = 0
    prev_e, prev_c = ens.expected_units_by_group.copy(), ens.counts_by_group.copy()
    for _ in range(20):
        before = ens.counters.get().reshape(len(COUNTERS), n)
        ens.advance(1)
        ens.flush()
        after = ens.counters.get().reshape(len(COUNTERS), n)
        nan = after[nan_row] > before[nan_row]
        stay = nan | (after[invalid_row] > before[invalid_row])
        refused += int(nan.sum())
        e, c = ens.expected_units_by_group.copy(), ens.counts_by_group.copy()
        np.testing.assert_array_equal((e - prev_e)[stay], (c - prev_c)[stay] * np.uint64(EV_UNIT))
        prev_e, prev_c = e, c
    assert refused > 0


@pytest.mark.parametrize("items, width", [(1, 16), (7, 16), (64, 1), (3, 8)])
def test_compaction_lists_the_valid_proposals(queue, items, width):
    """kernels/chain/compact.h against np.flatnonzero: the chains of the valid proposals in
    order, their count, and the rest of the last block the last valid chain again; with
    one work-item (CPUs) and with the work-group scan of GPUs (several work-items, runs
    that do not divide the chains), at valid rates from none to all."""
    if width not in kept_widths(queue, "metropolis", "f64"):
        pytest.skip(f"width {width} is not kept for metropolis f64 on this device")
    sc = Scene.cell(100.0, 0.025)
    opts = {**get_variant("metropolis").build_options(False, None), "LRT_SCALAR_CONSTRAINTS": 0,
            "LRT_WIDTH": width, "LRT_COMPACT_ITEMS": items}
    kernel = cl.Kernel(build_program(queue.context, sc, "f64", "entry/step_split.cl", opts), "compact_valid")
    n = 1024
    rng = np.random.default_rng(items)
    for rate in (0.0, 0.03, 0.29, 0.7, 1.0):
        prop = np.zeros((N_PROPOSAL_FIELDS, n))
        prop[PROPOSAL["VALID"]] = rng.random(n) < rate
        d_prop = cla.to_device(queue, prop.ravel())
        order = cla.to_device(queue, np.full(n, -5, np.int32))
        count = cla.zeros(queue, 1, np.uint32)
        kernel(queue, (items,), (items,), np.uint32(n), d_prop.data, order.data, count.data)
        want = np.flatnonzero(prop[PROPOSAL["VALID"]])
        c = int(count.get()[0])
        assert c == len(want)
        got = order.get()
        np.testing.assert_array_equal(got[:c], want)
        end = -(-c // width) * width
        assert (got[c:end] == (want[-1] if c else -5)).all()
        assert (got[end:] == -5).all()


def test_split_step_compaction_launches(queue):
    """The split step with the compaction and launch of a GPU (a work-group scan, one
    work-item per block: Layout's scan_items and compact_work_items) and with runs of
    several blocks per work-item, against the fused step: identical chains."""
    sc = Scene.cell(100.0, 0.025)
    states, _ = exact_start(queue, sc, 1024, seed=9)
    out = []
    for layout in (dict(split=False), dict(split=True, scan_items=5, compact_work_items=1024),
                   dict(split=True, scan_items=64, compact_work_items=3)):
        ens = _ensemble(queue, sc, "nodiv", 1024, seed=5, local_size=64, **layout)
        ens.set_states(states)
        ens.advance(12)
        out.append((ens.flush().copy(), ens.states(), ens.statistics(), ens.state.get(), ens.counters.get(),
                    ens.stats.get(), ens.bins.get(), ens.expected_units_by_group.copy()))
    for other in out[1:]:
        for got, want in zip(other[:2] + other[3:], out[0][:2] + out[0][3:]):
            np.testing.assert_array_equal(got, want)
        assert other[2] == out[0][2]
    assert 0.2 < out[0][2]["invalid_rate"] < 0.8


# the walk without a stencil in both precisions; with the stencil (kernels/entry/walk.cl) the Hastings
# variants with and without the gradient, T from the constraints and T = 1, and the unadjusted rule
@pytest.mark.parametrize("variant, precision", [("metropolis-T1", "f64"),
                                                pytest.param("metropolis-T1", "f32", marks=pytest.mark.slow),
                                                ("metropolis", "f32"), ("nodiv", "f64"),
                                                pytest.param("vardt-T1", "f32", marks=pytest.mark.slow),
                                                ("nomala-T1", "f64")])
def test_walk_follows_the_fused_step(queue, variant, precision):
    """The walk kernel (kernels/entry/walk.cl: many steps per launch, the chains in
    registers, the stencil around X' in the loop where the variant has one) at
    16, 8 and 1 chains per work-item, with launches that do not divide the steps
    and both histogram counts, against mcmc_step and the split step: identical
    chains, histograms, expected values, counters and statistics, at a cell
    where 40 % of the proposals are invalid (whose stencils the walk evaluates
    and the decision ignores)."""
    sc = Scene.cell(100.0, 0.025)
    states, _ = exact_start(queue, sc, 1024, seed=9, precision=precision)
    out = []
    kept = kept_widths(queue, variant, precision, walk=True)
    for kw in (dict(split=False), dict(split=True, walk_steps=1), dict(split=True, width=16, walk_steps=16),
               dict(split=True, width=8, walk_steps=5), dict(split=True, width=1, walk_steps=7, groups=7),
               dict(split=True, width=16, walk_steps=4, atomic_count=True)):
        if kw["split"] and kw.get("width", 1) not in kept:
            continue
        ens = _ensemble(queue, sc, variant, 1024, seed=5, precision=precision, local_size=64, **kw)
        assert ens.walk_steps == (kw["walk_steps"] if kw["split"] else 1)
        ens.set_states(states)
        ens.advance(15)
        ens.advance(22)
        out.append((ens.flush().sum(axis=0), ens.states(), ens.counters.get(), ens.stats.get(), ens.bins.get(),
                    ens.expected_units_by_group.sum(axis=0), ens.state.get()))
    assert len(out) >= 3
    for other in out[1:]:
        for a, b in zip(other, out[0]):
            np.testing.assert_array_equal(a, b)
    assert out[0][0].sum() == 37 * 1024
    assert layout_mod.walks(get_variant(variant))
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="walk_steps"):
            _ensemble(queue, sc, variant, 1024, walk_steps=bad)


def test_the_walk_cannot_run_the_divergence_term(queue):
    """A variant with the divergence term runs the split step whatever walk_steps asks."""
    sc = Scene.cell(100.0, 0.25)
    assert not layout_mod.walks(get_variant("full"))
    assert _ensemble(queue, sc, "full", 64, split=True, walk_steps=16).walk_steps == 1


@pytest.mark.parametrize("n, width", [(1000, 8), (1001, 1)])
def test_split_width_follows_the_chain_count(queue, n, width):
    """16 lanes need 16 | n: 1000 chains run 8 to a work-item, 1001 one, and
    both follow the fused step."""
    sc = Scene.cell(100.0, 0.25)
    states, _ = exact_start(queue, sc, n, seed=3)
    out = []
    for split in (False, True):
        ens = _ensemble(queue, sc, "metropolis", n, seed=4, split=split)
        ens.set_states(states)
        ens.advance(5)
        out.append((ens.width, ens.flush().copy(), ens.states()))
    # the chooser's width among those that divide n (lrt_cl/opencl/probe.py; tests/test_devices.py tests the choice)
    from lrt_cl.opencl.probe import width_for
    from lrt_cl.programs.layout import chains_program
    expected = width_for(queue.device, chains_program(StepBuild(get_variant("metropolis"))), divides=n)
    assert (out[0][0], out[1][0]) == (1, expected) and expected <= width and n % expected == 0
    np.testing.assert_array_equal(out[1][1], out[0][1])
    np.testing.assert_array_equal(out[1][2], out[0][2])
    with pytest.raises(ValueError, match="width must be one of"):
        _ensemble(queue, sc, "metropolis", n, split=True, width=16)


def test_run_is_reproducible_and_complete(queue):
    ref = reference(100, 0.25, queue=queue)
    recs = [run("metropolis", 100, 0.25, 2e5, chains=2048, seed=42, reference=ref, queue=queue) for _ in range(2)]
    np.testing.assert_array_equal(recs[0]["counts"], recs[1]["counts"])
    r = recs[0]
    assert r["counts"].dtype == np.uint64 and r["counts"].shape == (180,)
    assert r["counts_by_group"].shape == (64, 180)
    assert int(r["counts"].sum()) == int(r["steps"]) == 2048 * 98
    assert len(r["err_steps"]) >= 10 * np.log10(98) and np.all(np.diff(r["err_steps"]) > 0)
    assert np.all(np.diff(r["err_seconds"]) >= 0)
    assert 0.1 < float(r["acceptance"]) < 0.5
    # one short run's eps_mcse / eps: 0.90-1.20 over seeds 1-7 and 42 (sd ~0.09), so the band
    # [1/1.5, 1.5] is >= 3.7 sd from 1 (the run is seeded: 1.06); the calibration itself: test_convergence.test_mcse_is_calibrated
    assert 1 / 1.5 < float(r["eps_mcse"]) / float(r["eps"]) < 1.5


#: expected acceptance per variant and cell: the pilot's target for the tuned variants (metropolis and
#: metropolis-T1 0.234, vardt-T1 0.574: method.md 8), otherwise as measured by experiments/decorrelation.py
#: (1e4 chains, seed 101; docs/results-chains.md).  Band +-0.03: three times the spread of the tuned
#: variants around their targets over the four cells (0.229-0.238, 0.571-0.581); the sampling error of
#: 4e4 x K decisions is below 0.003.
ACCEPTANCE = {
    (100.0, 0.25): dict(full=0.696, nodiv=0.695, nograd=0.495, **{"full-fixdt": 0.949}),
    (100.0, 0.025): dict(full=0.551, nodiv=0.557, nograd=0.505, **{"full-fixdt": 0.907}),
    (1e4, 0.25): dict(full=0.372, nodiv=0.373, nograd=0.162, **{"full-fixdt": 0.977}),
    (1e4, 0.025): dict(full=0.686, nodiv=0.691, nograd=0.495, **{"full-fixdt": 0.947}),
}
TUNED_ACCEPTANCE = {"metropolis": 0.234, "metropolis-T1": 0.234, "vardt-T1": 0.574}
ACCEPTANCE_BAND = 0.03


def _stationarity(queue, cell_data, name, cell, states=None, **kw):
    """The stationarity test at the cell's K and chains, from the cell's exact start (or `states`)."""
    sc, ref, cell_states, _ = cell_data(*cell)
    states = cell_states if states is None else states
    v = get_variant(name)
    chains, steps = stationarity_size(v, sc, len(states))
    build = StepBuild(v, kw.pop("precision", "f64"), kw.pop("scalar_constraints", False), kw.pop("broken_term", None))
    return stationarity_test(queue, sc, build, ref, states[:chains], steps=steps, seed=101, **kw)


def _stationarity_failures(r, name, cell, max_nan_rate: float = 0.0) -> list:
    """What the stationarity test rejects in a result: chi-square outside its band, NaN
    proposals (more than max_nan_rate of them) or a state that is not finite, a chain's cached bin that is not its state's,
    fewer than 80 % of the chains moved, acceptance outside its band, lag-K autocorrelation
    above 0.5 (or NaN).  For the pilot-tuned variants the acceptance band checks the pilot
    only: it tunes to its target whatever the kernel computes."""
    expected = TUNED_ACCEPTANCE.get(name) or ACCEPTANCE[cell][name]
    checks = {"chi2": not r["passed"],
              "nan": r["nan_count"] > max_nan_rate * r["chains"] * r["steps"] or not r["states_finite"],
              "bins": not r["bins_consistent"], "moved": r["moved_fraction"] < 0.8,
              "acceptance": abs(r["acceptance"] - expected) > ACCEPTANCE_BAND,
              "decorrelation": not r["lag_autocorrelation"] <= MAX_LAG_AUTOCORRELATION}
    print(f"{name:14s} g={cell[0]:g} ra={cell[1]:g}: chi2/dof {r['chi2_per_dof']:.3f} (band {r['band']:.3f}), "
          f"{r['chains']} chains x {r['steps']} steps, acceptance {r['acceptance']:.3f} (expected {expected:.3f}), "
          f"moved {r['moved_fraction']:.3f}, lag autocorrelation {r['lag_autocorrelation']:.2f}, "
          f"nan {r['nan_count']}: {[k for k, bad in checks.items() if bad] or 'passed'}")
    return [k for k, bad in checks.items() if bad]


#: the small holes' cells run in make test-full only: their T = 1 chains need K = 16000-32000
#: steps (3 minutes a cell here, a quarter of make test); the broken controls below still run
#: six of their cases there
STATIONARITY_CELLS = [pytest.param(g, ra, marks=pytest.mark.slow) if ra < 0.1 else (g, ra) for g, ra in CELLS]


@pytest.mark.parametrize("g, ra", STATIONARITY_CELLS)
def test_stationarity_hastings_variants(queue, cell_data, g, ra):
    """Exact start, K steps (validation.DECORRELATION_STEPS: the lag-K autocorrelation of ln I
    <= 0.5, asserted), chi-square of the final states; and the acceptance in its band and at least
    80 % of the chains moved, which chi-square alone cannot see (a kernel that never moves keeps
    the target)."""
    _, _, states, info = cell_data(g, ra)
    # SIR from a pool of 100 valid candidates per chain: 0.7-1.7 % duplicated starts
    # (measured; most at g = 1e4, r_a = 0.25 where the pool's weights vary most)
    assert info["duplicates"] < 0.03 * len(states)
    failures = {name: _stationarity_failures(_stationarity(queue, cell_data, name, (g, ra)), name, (g, ra))
                for name in HASTINGS_VARIANTS}
    assert not any(failures.values()), failures


def test_stationarity_float32(queue, cell_data):
    """The same test in float32 on g = 100, r_a = 0.25 (states drawn in float32, the f64 cell's
    K and expected acceptance): float32 is the speed option, so its chains must keep the
    target too.  (The extremes: tests/test_stability.py.)"""
    cell = (100.0, 0.25)
    states, _ = exact_start(queue, Scene.cell(*cell), 40_000, seed=3, precision="f32")
    failures = {name: _stationarity_failures(_stationarity(queue, cell_data, name, cell, states=states,
                                                           precision="f32"), name, cell)
                for name in HASTINGS_VARIANTS}
    assert not any(failures.values()), failures


#: broken controls: one term left out of the Hastings ratio (variants.BROKEN_TERMS) must make the
#: stationarity test fail.  Measured with the test's K and chains, seed 101 (experiments/broken_controls.py,
#: docs/results-chains.md: chi2/dof against the band 1 +- 0.57, acceptance against expected):
#: - det_m fails for every preconditioned variant on three cells (chi2/dof 2.5-8.5), not at g = 1e4,
#:   r_a = 0.25 (1.0-1.3: the two lobe constraints dominate M there, det M hardly varies)
#: - reverse_drift fails for every variant with a drift on every cell (chi2/dof 2.3-26, or the
#:   acceptance), except at g = 1e4, r_a = 0.25 for nograd (0.99) and vardt-T1 (0.85)
#: - dt fails by the acceptance at g = 1e4, r_a = 0.25 for full and nodiv (0.12 for 0.37), by
#:   chi2/dof at g = 1e4, r_a = 0.025 for full (1.84, too near the band for a control); nograd
#:   and vardt-T1 nowhere: test_merged_log_ratio_sees_each_term sees it on far pairs
#: (the charts' Jacobians cancel exactly, and the ratio has no such term: test_chart_jacobians_cancel_in_the_ratio)
#: The pilot tunes the broken kernel, so a tuned variant's acceptance is no evidence.  Each control
#: listed below is far from passing (chi2/dof >= 3.0, or the acceptance 0.25 off).
BROKEN_CONTROLS = [("det_m", "full", (100.0, 0.25)), ("det_m", "full", (1e4, 0.025)),
                   ("det_m", "nodiv", (100.0, 0.025)), ("det_m", "nograd", (100.0, 0.025)),
                   ("det_m", "metropolis", (100.0, 0.025)), ("det_m", "full-fixdt", (1e4, 0.025)),
                   ("reverse_drift", "full", (100.0, 0.25)), ("reverse_drift", "nodiv", (100.0, 0.25)),
                   ("reverse_drift", "nograd", (100.0, 0.025)), ("reverse_drift", "full-fixdt", (100.0, 0.25)),
                   ("reverse_drift", "vardt-T1", (100.0, 0.25)),
                   ("dt", "full", (1e4, 0.25)), ("dt", "nodiv", (1e4, 0.25))]


@pytest.mark.parametrize("term, name, cell", BROKEN_CONTROLS,
                         ids=[f"{t}-{v}-g{c[0]:g}-ra{c[1]:g}" for t, v, c in BROKEN_CONTROLS])
def test_broken_hastings_control_fails(queue, cell_data, term, name, cell):
    r = _stationarity(queue, cell_data, name, cell, broken_term=term)
    failed = _stationarity_failures(r, name, cell)
    # the acceptance counts only where no pilot retunes the step to its target
    seen = {"chi2"} if name in TUNED_ACCEPTANCE else {"chi2", "acceptance"}
    assert set(failed) & seen, r


def test_unadjusted_bias_is_detected(queue, cell_data):
    """nomala (variant 9) drifts away from the target where its bias is largest:
    g = 100, r_a = 0.25 (experiments/unadjusted_bias.py, 1e5 chains, K = 20:
    chi2/dof 3.95 there, 2.76 / 1.76 / 2.19 on the other cells; run error
    0.078 against an MCSE of 0.012 after 4e6 steps)."""
    sc, ref, states, _ = cell_data(100.0, 0.25)
    r = stationarity_test(queue, sc, StepBuild(get_variant("nomala")), ref, states, steps=20, seed=101)
    assert r["chi2_per_dof"] > 1 + r["band"], r


def test_resource_limits_are_refused_up_front(queue):
    from lrt_cl.core.buffers import ensemble_buffers
    from lrt_cl.core.errors import ResourceError
    from lrt_cl.programs.chains import check_resources
    dev = queue.device
    too_many = int(dev.max_mem_alloc_size // (N_FIELDS * 8)) + 1
    with pytest.raises(ResourceError, match="MAX_MEM_ALLOC_SIZE"):
        check_resources(dev, ensemble_buffers(too_many, 64, 180, np.float64))
    with pytest.raises(ResourceError, match="MAX_WORK_GROUP_SIZE"):
        check_resources(dev, ensemble_buffers(1024, 64, 180, np.float64), local_size=dev.max_work_group_size * 2)
    check_resources(dev, ensemble_buffers(16384, 64, 180, np.float64, stencil=288))


def test_kernel_arg_dtypes_come_from_the_kernel(queue):
    """typed_kernel declares each scalar argument with the type the kernel's own argument
    list gives (the build's real for real_t / scalar_t), and refuses a type it cannot map."""
    from lrt_cl.core.step_params import STEP_PARAM_FIELDS
    from lrt_cl.opencl.kernel_build import build_program, kernel_arg_dtypes
    src = ("typedef float scalar_t; typedef scalar_t real_t;\n"
           "kernel void k(uint n, global real_t *a, ulong s, scalar_t h, int z) {}\n"
           "kernel void bad(global float *a, char c) {}\n")
    # not from pyopencl's binary cache: a program Intel's runtime loads from a binary has no argument info
    prg = cl.Program(queue.context, src).build(options=["-cl-kernel-arg-info"], cache_dir=False)
    assert kernel_arg_dtypes(cl.Kernel(prg, "k"), "f32") == [np.uint32, None, np.uint64, np.float32, np.int32]
    with pytest.raises(TypeError, match="'char'"):
        kernel_arg_dtypes(cl.Kernel(prg, "bad"), "f32")
    step = cl.Kernel(build_program(queue.context, Scene.cell(100, 0.25), "f64", "entry/step.cl",
                                   get_variant("full").build_options()), "mcmc_step")
    params = [np.float64] * len(STEP_PARAM_FIELDS)
    assert kernel_arg_dtypes(step, "f64") == [None, np.uint32] + [None] * 6 + [np.uint32, np.uint64] + params


def test_chart_derivatives_need_a_stencil(queue):
    sc = Scene.cell(100, 0.25)
    states, _ = exact_start(queue, sc, 16, seed=9)
    ens = _ensemble(queue, sc, "metropolis-T1", 16, groups=1)
    with pytest.raises(ValueError, match="no chart stencil"):
        ens.probes.chart_derivatives(states)
    p = ens.probes.preconditioners(states)          # M = I, no drift, dt fixed
    identity = np.zeros(10)
    identity[[0, 2, 5, 9]] = 1.0
    np.testing.assert_array_equal(p["L"], np.broadcast_to(identity, (16, 10)))
    assert p["ok"].all() and not p["b"].any()
    np.testing.assert_array_equal(p["dt"], np.float64(1e-4))         # _ensemble's dt_fixed at T = 1


def test_chart_derivatives_are_the_variants_stencil(queue):
    """init_chains stores ln I's differences at G's points for every variant with a
    stencil, so nograd (whose step reads no gradient; experiments/fd_steps.py) gives the
    same G and grad ln I as full, bit for bit."""
    sc = Scene.cell(100, 0.25)
    states, _ = exact_start(queue, sc, 64, seed=9)
    full = _ensemble(queue, sc, "full", 64).probes.chart_derivatives(states)
    nograd = _ensemble(queue, sc, "nograd", 64).probes.chart_derivatives(states)
    for k in ("G", "grad"):
        np.testing.assert_array_equal(nograd[k], full[k])
    assert np.abs(full["grad"]).max() > 0


@pytest.mark.parametrize("layout", ["fused", "split", "walk", "gpu"])
def test_an_ensemble_gives_its_layout_resolved_and_that_layout_gives_the_same_chains(queue, layout):
    """Chains.layout: every choice made for the device, as one value (the run record's
    "schedule"); an ensemble built from it runs the same schedule and the same chains."""
    sc = Scene.cell(100.0, 0.025)
    states, _ = exact_start(queue, sc, 256, seed=4)
    name = "metropolis-T1" if layout == "walk" else "nodiv"
    first = _ensemble(queue, sc, name, 256, groups=3, **Layout.named(layout).to_json())
    resolved = first.layout
    assert None not in (resolved.split, resolved.walk_steps, resolved.width, resolved.atomic_count,
                        resolved.local_size)
    again = _ensemble(queue, sc, name, 256, groups=3, **resolved.to_json())
    assert again.layout == resolved
    for ens in (first, again):
        ens.set_states(states)
        ens.advance(5)
    np.testing.assert_array_equal(first.state.get(), again.state.get())
    np.testing.assert_array_equal(first.flush(), again.flush())
    if layout == "gpu":
        assert resolved.width == 1 and resolved.atomic_count and resolved.scan_items == schedules.SCAN_COMPACT_ITEMS


@pytest.mark.parametrize("variant, cell, walks", [("metropolis", (1e4, 0.25), True),
                                                  ("metropolis", (100.0, 0.025), False),
                                                  ("metropolis-T1", (100.0, 0.025), True),
                                                  ("nograd", (1e4, 0.25), False)])
def test_the_layout_chooser_walks_where_few_proposals_are_invalid(queue, variant, cell, walks):
    """tuning.chosen_schedule: the walk kernel where the variant has no stencil, or a stencil
    and at most WALK_MAX_INVALID of its proposals invalid (0.3 % for metropolis at g = 1e4,
    r_a = 0.25; 70 % at r_a = 0.025), never with the divergence term; a run records it."""
    from lrt_cl.mcmc.tuning import chosen_schedule, resolve_time_steps
    from lrt_cl.programs.schedules import layout_of_schedule
    sc = Scene.cell(*cell)
    states, _ = exact_start(queue, sc, 1024, seed=3)
    build = StepBuild(get_variant(variant), "f64")
    params, _ = resolve_time_steps(build, build.default_params(sc), sc, queue, states, 1)
    name = chosen_schedule(queue, sc, build, params, states, 1)
    assert name == ("walk" if walks else "split")
    ens = _ensemble(queue, sc, variant, 1024, **layout_of_schedule(name).to_json())
    assert (ens.walk_steps > 1) == walks
