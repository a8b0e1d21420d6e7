"""The kernels' preconditioner, drift, time step and proposal density against an
independent long-double numpy oracle (tests/oracle.py), on the code path each
layout really runs:

- init_chains (stencil_all and stencil_precondition in one work-item, as the fused
  step runs them) fills the cached ln I, L, b, dt and the whitened drift parts of
  each state;
- one split step (propose / stencil / accept kernels) refills them at every state
  it moved to, from the stencil kernel's differences;
- the walk kernel (metropolis-T1) caches ln I;
- init_chains' stencil differences give G and grad ln I_sm
  (ChainProbes.chart_derivatives), the probe kernel ln q(X -> X').

Tolerances.  Kernel and oracle difference at the same chart points, so their
central differences have the same truncation error; what differs is rounding.  A
first derivative with step h carries a relative rounding error of about
eps_p / h (eps_p: the precision's machine epsilon), the divergence term, a
difference of Jacobians over 2 h2, about eps_g / (h_div h2) + eps_p / h2 (div_scale;
eps_g: the epsilon of its points, float64 in both precisions); the condition of the
path and of M multiplies both.  Each quantity's per-state tolerance is that scale
times a factor FACTOR[q] set at 10x the largest ratio measured over the cells, both
precisions and both layouts (python tests/test_oracle.py prints the ratios).  In
float32 that tolerance is wide (eps/h = 4e-5 x the factor), so each quantity's mean
signed relative error over the states (its bias) is held to BIAS[precision] too:
the rounding errors average out over ~1000 states, a wrong factor or sign in a
formula does not.
"""
import numpy as np
import oracle
import pytest

from lrt_cl.core.buffers import EV_UNIT, N_FIELDS, N_PROPOSAL_FIELDS, PROPOSAL, STATE
from lrt_cl.core.scene import Scene
from lrt_cl.core.step_params import DELTA_MAX, DIV_PRECISION, StepParams
from lrt_cl.core.variants import StepBuild, f32_divergence_warning, get_variant
from lrt_cl.mcmc.start import exact_start
from lrt_cl.programs.chains import Chains
from lrt_cl.programs.layout import Layout

pytestmark = pytest.mark.oracle

SECTION = Scene().section_radius
#: the four grid cells, the extremes of docs/stability.md (experiments/extremes.py) and g = 1, r_a = 1e-3
CELLS = [(100.0, 0.25), (100.0, 0.025), (1e4, 0.25), (1e4, 0.025), (1.0, 0.25), (1.0, 1e-3), (1e6, 0.25),
         (1e6, 1e-3), (100.0, 1e-3), (1e4, 0.95 * SECTION)]
TWO_CELLS = [(100.0, 0.25), (1e4, 0.025)]
N_STATES = 1024
#: kappa != 1, so that kappa and kappa^2 differ in the dt rule
PARAMS = dict(dt_fixed=0.01, dt_max=0.3, kappa=0.7, reg=1.0 / DELTA_MAX ** 2)

#: per-state tolerance factor of each quantity, in units of its rounding scale (eps/h,
#: or div_scale where the divergence term enters); the measured maxima over every case in the
#: comments (python tests/test_oracle.py)
FACTOR = dict(M=20,          # 2.2
              b=3e4,         # 380 (nodiv, g = 1e4, r_a = 0.025); 2.7e3 for nograd at g = 1e6, r_a = 0.25
              dt=300,        # 49 (g = 1e6)
              grad_w=6e3,    # 590 (g = 1e6)
              div_w=5e4,     # 4.8e3 (g = 1e6, r_a = 0.25)
              G=10,          # 0.70
              grad=150,      # 13.8
              log_q=10,      # 0.99 (units of div_scale: ln q holds b_div)
              log_i=50)      # 4.9, in units of eps (|ln I| + g1 + g2)
#: largest |bias| (mean relative error projected on the oracle's value, over the states);
#: measured maxima in the comments.  A factor 1.1 on a term moves its bias by ~0.1.
BIAS = {"f64": dict(b=1e-5, dt=1e-5, grad_w=1e-5, div_w=1e-4),      # 4.3e-8, 2.6e-8, 3e-11, 8.2e-6
        "f32": dict(b=5e-3, dt=1e-4, grad_w=2e-3, div_w=5e-3)}      # 6.8e-4, 5.5e-6, 1.9e-4, 4.0e-4


def _eps(precision):
    return float(np.finfo(np.float64 if precision == "f64" else np.float32).eps)


_STATES = {}


def _states(queue, cell, precision):
    if (cell, precision) not in _STATES:
        _STATES[(cell, precision)] = exact_start(queue, Scene.cell(*cell), N_STATES, seed=11, precision=precision)[0]
    return _STATES[(cell, precision)]


def kernel_fields(ens):
    """The cached quantities of every chain's state: X, ln I, L (lower, 4 x 4), M = L L^T,
    b, dt and the whitened drift parts (lrt_cl.core.buffers.STATE; L packed by rows, linalg4.h TRI)."""
    s = ens.state.get().reshape(N_FIELDS, ens.n).astype(np.float64)
    L = np.zeros((ens.n, 4, 4))
    for k, (i, j) in enumerate((i, j) for i in range(4) for j in range(i + 1)):
        L[:, i, j] = s[STATE["L"] + k]
    return dict(X=s[STATE["V1"]:STATE["W"] + 3].T, log_i=s[STATE["LOGI"]], L=L, M=L @ L.transpose(0, 2, 1),
                b=s[STATE["B"]:STATE["B"] + 4].T, dt=s[STATE["DT"]], grad_w=s[STATE["GRAD_W"]],
                div_w=s[STATE["DIV_W"]])


def _rel(kernel, reference):
    reference = np.asarray(reference, np.float64)
    k, r = kernel.reshape(len(kernel), -1), reference.reshape(len(reference), -1)
    return np.linalg.norm(k - r, axis=1) / np.maximum(np.linalg.norm(r, axis=1), 1e-300)


def _bias(kernel, reference):
    """Mean over the states of the kernel's error projected on the oracle's value, relative
    to it: (k - o).o / |o|^2 (for scalars (k - o) / o).  A factor 1 + d on a term gives
    about d times that term's share; rounding errors average out."""
    reference = np.asarray(reference, np.float64)
    k, r = kernel.reshape(len(kernel), -1), reference.reshape(len(reference), -1)
    norm2 = np.sum(r * r, axis=1)
    live = norm2 > 0
    return float(np.mean(np.sum((k - r) * r, axis=1)[live] / norm2[live])) if live.any() else 0.0


def log_i_scale(precision, o, scene):
    """Rounding scale of ln I_sm: eps (|ln I| + g1 + g2): the lobe terms g ln cos theta carry
    g times the rounding of cos theta."""
    return _eps(precision) * (np.abs(o) + scene.g1 + scene.g2)


def _fd(precision) -> StepParams:
    """The finite-difference steps of a default build in `precision` (h, h_div, h2)."""
    return StepParams.defaults(Scene(), precision)


def div_scale(precision) -> float:
    """Rounding scale of the divergence term: its points' rounding (in DIV_PRECISION) over
    h_div h2, and the working precision's rounding of the stored differences and the metrics,
    over h2 (the difference of two D's)."""
    fd = _fd(precision)
    geometry = precision if precision == "f64" else DIV_PRECISION
    return _eps(geometry) / (fd.h_div * fd.h2) + _eps(precision) / fd.h2


def compare(fields, pre, variant, precision, where, scene):
    """Assert every cached quantity of the kernel against the oracle; returns the
    measured ratios to the rounding scales (for the table in __main__)."""
    s1, s2 = _eps(precision) / _fd(precision).h, div_scale(precision)
    s_b = s2 if variant.div else s1
    ratios = {}
    checks = [("log_i", fields["log_i"], pre["log_i"], None),
              ("M", fields["M"], pre["M"], s1), ("b", fields["b"], pre["b"], s_b),
              ("dt", fields["dt"], pre["dt"], s_b), ("grad_w", fields["grad_w"], pre["grad_w"], s1),
              ("div_w", fields["div_w"], pre["div_w"], s2)]
    for name, k, o, scale in checks:
        if name == "log_i":
            # ln I at the state itself: no difference, rounding of ln I's own size
            o = np.asarray(o, np.float64)
            r = np.abs(k - o) / log_i_scale(precision, o, scene)
            ratios[name] = float(r.max())
            assert r.max() <= FACTOR["log_i"], f"{where}: ln I differs by {r.max():.3g} x eps (|ln I| + g1 + g2)"
            continue
        if not np.any(np.asarray(o, np.float64)):
            # a term the variant does not have: exactly zero in the kernel too
            assert not np.any(k), f"{where}: {name} should be 0 for {variant.name}"
            continue
        r = _rel(k, o) / scale
        ratios[name] = float(r.max())
        worst = int(np.argmax(r))
        assert r[worst] <= FACTOR[name], (
            f"{where}: {name} of state {worst} differs from the oracle by {r[worst] * scale:.3g} relative, "
            f"above {FACTOR[name]} x the rounding scale {scale:.2g}")
        if name != "M":          # M = G^T G + eps I is positive; its bias is that of G
            b = _bias(k, o)
            ratios[name + " bias"] = b
            assert abs(b) <= BIAS[precision][name], f"{where}: {name} is biased by {b:.3g} against the oracle"
    return ratios


def _step_params(precision, **params) -> StepParams:
    fd = _fd(precision)
    return StepParams(h=fd.h, h_div=fd.h_div, h2=fd.h2, **dict(PARAMS, **params))


def _ensemble(queue, variant, cell, precision, split=True, **params):
    states = _states(queue, cell, precision)
    ens = Chains(queue, Scene.cell(*cell), StepBuild(variant, precision), len(states), 5,
                 _step_params(precision, **params), layout=Layout(split=split))
    ens.set_states(states)
    return ens


def _oracle(X, cell, variant, precision):
    fd = _fd(precision)
    return oracle.preconditioner(X.astype(np.longdouble), Scene.cell(*cell), variant, h=fd.h, h_div=fd.h_div,
                                 h2=fd.h2, **PARAMS)


def test_only_the_all_float32_step_warns_of_its_divergence_term():
    """variants.f32_divergence_warning: the default float32 step takes its divergence term in
    float64 (no warning); the all-float32 step (StepBuild.all_float32) is warned of."""
    for name in ("full", "nograd", "nomala", "nodiv"):
        v = get_variant(name)
        assert f32_divergence_warning(StepBuild(v, "f32")) is None
        assert f32_divergence_warning(StepBuild(v, "f64")) is None
        assert (f32_divergence_warning(StepBuild(v, "f32").all_float32()) is not None) == v.div


CASES = ([("full", c) for c in CELLS]
         + [(v, c) for v in ("nodiv", "nograd", "metropolis", "vardt-T1", "full-fixdt") for c in TWO_CELLS])


def _params(cases):
    return [pytest.param(name, cell, prec, id=f"{name}-{prec}-g{cell[0]:g}-ra{cell[1]:g}")
            for name, cell in cases for prec in ("f64", "f32")]


@pytest.mark.parametrize("name, cell, precision", _params(CASES))
def test_cached_preconditioner_of_each_layout_matches_the_oracle(queue, name, cell, precision):
    v = get_variant(name)
    ens = _ensemble(queue, v, cell, precision)
    start = kernel_fields(ens)                      # init_chains
    compare(start, _oracle(start["X"], cell, v, precision), v, precision, f"{name} {precision} {cell} init",
            Scene.cell(*cell))
    ens.advance(1)                                  # the split step
    after = kernel_fields(ens)
    moved = np.any(after["X"] != start["X"], axis=1)
    assert moved.sum() > N_STATES // 10, "too few proposals accepted to test the split step"
    step = {k: x[moved] for k, x in after.items()}
    compare(step, _oracle(step["X"], cell, v, precision), v, precision, f"{name} {precision} {cell} split step",
            Scene.cell(*cell))


#: the float64 drift in float32 (the float32 issue's tolerances): the bias of |L^T b_div| over
#: the states, and the whitened per-state error |L^T (b - b_o)| / |L^T b_o| at its 99th percentile
F64_DRIFT_BIAS = 0.01
F64_DRIFT_Q99 = 0.10


def divergence_errors(fields, pre):
    """(bias of |L^T b_div|, 99th percentile of the per-state whitened error) of the kernel's
    drift b against the oracle's b_div, for a variant whose drift is the divergence term
    alone (nograd), whitened with the oracle's L."""
    L = pre["L"].astype(np.float64)
    b_o = pre["b_div"].astype(np.float64)
    w_o = np.linalg.norm(np.einsum("nji,nj->ni", L, b_o), axis=1)
    err = np.linalg.norm(np.einsum("nji,nj->ni", L, fields["b"] - b_o), axis=1) / w_o
    return float(np.mean(fields["div_w"] / w_o - 1.0)), float(np.quantile(err, 0.99))


def _f64_drift_params(cells):
    out = [pytest.param(c, "default", id=f"g{c[0]:g}-ra{c[1]:g}") for c in cells]
    # the control: the all-float32 step's term is not the float64 drift at this extreme (bias +150 %)
    out.append(pytest.param((1e6, 1e-3), "all-f32", id="all-f32-g1e6-ra0.001"))
    return out


@pytest.mark.parametrize("cell, build", _f64_drift_params(CELLS))
def test_float32_divergence_term_is_the_float64_drift(queue, cell, build):
    """float32's divergence term against the oracle's at float64's steps (h_div, h2), where
    init_chains (float64 program at width 1) and the split step (at its chosen width) compute
    it: bias <= 1 %, per-state error <= 10 % on 99 % of states.  The all-float32 step must
    fail it at g = 1e6, r_a = 1e-3 (the test's power)."""
    v = get_variant("nograd")
    b = StepBuild(v, "f32") if build == "default" else StepBuild(v, "f32").all_float32()
    fd = b.default_params(Scene.cell(*cell))
    states = _states(queue, cell, "f32")
    ens = Chains(queue, Scene.cell(*cell), b, len(states), 5,
                 StepParams(h=fd.h, h_div=fd.h_div, h2=fd.h2, **PARAMS), layout=Layout(split=True))
    ens.set_states(states)
    f64 = _fd("f64")
    where = []
    start = kernel_fields(ens)
    ens.advance(1)
    after = kernel_fields(ens)
    moved = np.any(after["X"] != start["X"], axis=1)
    assert moved.sum() > N_STATES // 10, "too few proposals accepted to test the split step"
    for name, fields in (("init", start), ("split step", {k: x[moved] for k, x in after.items()})):
        pre = oracle.preconditioner(fields["X"].astype(np.longdouble), Scene.cell(*cell), v, h=fd.h,
                                    h_div=f64.h_div, h2=f64.h2, **PARAMS)
        bias, q99 = divergence_errors(fields, pre)
        where.append((name, bias, q99))
    print(f"divergence term, {build} float32 step, g = {cell[0]:g}, r_a = {cell[1]:g}: "
          + ", ".join(f"{name} bias {bias:+.2e} q99 {q99:.2e}" for name, bias, q99 in where))
    bad = [w for w in where if abs(w[1]) > F64_DRIFT_BIAS or w[2] > F64_DRIFT_Q99]
    if build == "default":
        assert not bad, f"the float32 divergence term is not the float64 drift: {bad}"
    else:
        assert len(bad) == 2, f"the all-float32 term passes the float64 drift's tolerances: {where}"


@pytest.mark.parametrize("precision", ["f64", "f32"])
@pytest.mark.parametrize("cell", TWO_CELLS, ids=lambda c: f"g{c[0]:g}-ra{c[1]:g}")
def test_derivatives_and_proposal_density_match_the_oracle(queue, cell, precision):
    v = get_variant("full")
    h = _fd(precision).h
    eps = _eps(precision)
    ens = _ensemble(queue, v, cell, precision)
    X = kernel_fields(ens)["X"]
    pre = _oracle(X, cell, v, precision)
    # G and grad ln I_sm from init_chains' stencil
    n = len(X)
    d = ens.probes.chart_derivatives(X)
    rG = _rel(d["G"], pre["G"]) / (eps / h)
    assert rG.max() <= FACTOR["G"], f"G: {rG.max():.3g} x eps/h"
    rg = _rel(d["grad"], pre["grad"]) / (eps / h)
    assert rg.max() <= FACTOR["grad"], f"grad ln I: {rg.max():.3g} x eps/h"
    # ln q(X -> X') for X' drawn from the oracle's own proposal at X
    rng = np.random.default_rng(3)
    xi = rng.normal(size=(n, 4))
    L = pre["L"].astype(np.float64)
    z = np.linalg.solve(L.transpose(0, 2, 1), xi[:, :, None])[:, :, 0]          # L^T z = xi: T xi
    dt = pre["dt"].astype(np.float64)[:, None]
    u = dt * pre["b"].astype(np.float64) + np.sqrt(dt) * z
    to = oracle.chart_point(X.astype(np.longdouble), pre["basis"], u.astype(np.longdouble))
    to = np.asarray(to, np.float64).astype(ens.dtype).astype(np.float64)      # as the kernel holds X'
    lq_kernel = ens.probes.proposal_log_q(X, to)
    lq_oracle = np.asarray(oracle.log_q(pre, X, to), np.float64)
    # relative to 1 + |ln q|, in units of the divergence term's rounding scale: the density holds
    # b, whose divergence term carries that rounding
    size = 1.0 + np.abs(lq_oracle)
    r = np.abs(lq_kernel - lq_oracle) / size / div_scale(precision)
    assert r.max() <= FACTOR["log_q"], f"ln q: {r.max():.3g} x the div term's scale (state {int(np.argmax(r))})"


@pytest.mark.parametrize("precision", ["f64", "f32"])
@pytest.mark.parametrize("cell", TWO_CELLS, ids=lambda c: f"g{c[0]:g}-ra{c[1]:g}")
def test_walk_kernel_caches_ln_i_of_the_oracle(queue, cell, precision):
    v = get_variant("metropolis-T1")
    # a raw chart step (radians) well inside the narrowest lobe, so that most proposals move
    ens = _ensemble(queue, v, cell, precision, dt_fixed=1e-6)
    assert ens.walk_steps > 1
    start = kernel_fields(ens)
    ens.advance(ens.walk_steps)
    after = kernel_fields(ens)
    moved = np.any(after["X"] != start["X"], axis=1)
    assert moved.sum() > N_STATES // 10
    X = after["X"][moved].astype(np.longdouble)
    sc = Scene.cell(*cell)
    from twin import twin_eval
    ref = np.asarray(twin_eval(X, np.longdouble(sc.g1), np.longdouble(sc.g2), np.longdouble(sc.ra))["log_i"],
                     np.float64)
    err = np.abs(after["log_i"][moved] - ref) / log_i_scale(precision, ref, sc)
    assert err.max() <= FACTOR["log_i"], f"ln I of the walk's states: {err.max():.3g} x eps (|ln I| + g1 + g2)"
    # metropolis-T1 has M = I, no drift and the fixed dt
    np.testing.assert_array_equal(after["M"][moved], np.broadcast_to(np.eye(4), (int(moved.sum()), 4, 4)))
    assert not np.any(after["b"]) and np.all(after["dt"] == ens.dtype(ens.step_params.dt_fixed))


def _ratio_table():
    """The measured ratios behind FACTOR and BIAS: every case, both layouts."""
    from lrt_cl.programs.device_choice import get_queue
    queue = get_queue()
    FACTOR.update({k: float("inf") for k in FACTOR})
    for limits in BIAS.values():
        limits.update({k: float("inf") for k in limits})
    worst = {}
    for name, cell in CASES:
        for prec in ("f64", "f32"):
            v = get_variant(name)
            ens = _ensemble(queue, v, cell, prec)
            start = kernel_fields(ens)
            r0 = compare(start, _oracle(start["X"], cell, v, prec), v, prec, "", Scene.cell(*cell))
            ens.advance(1)
            after = kernel_fields(ens)
            moved = np.any(after["X"] != start["X"], axis=1)
            step = {k: x[moved] for k, x in after.items()}
            r1 = compare(step, _oracle(step["X"], cell, v, prec), v, prec, "", Scene.cell(*cell))
            line = "  ".join(f"{k} {max(abs(r0.get(k, 0)), abs(r1.get(k, 0))):.2g}" for k in r0)
            print(f"{name:10s} {prec} g={cell[0]:g} ra={cell[1]:g}  {line}", flush=True)
            for k in r0:
                key = (k, prec) if "bias" in k else k
                worst[key] = max(worst.get(key, 0), abs(r0[k]), abs(r1.get(k, 0)))
    print("largest:",
          ", ".join(f"{k}: {x:.2g}" for k, x in sorted(worst.items(), key=str)))


if __name__ == "__main__":
    _ratio_table()


@pytest.mark.parametrize("name", ["full", "metropolis", "vardt-T1"])
@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_the_proposal_is_the_gaussian_of_its_density(queue, name, precision):
    """The split step's propose kernel draws u = dt b + sqrt(dt) T xi (method.md 5); its u
    (the scratch field P_U, kernels/entry/step_split.cl) whitened with the oracle-checked cache
    of X, xi = L^T (u - dt b) / sqrt(dt), must be N(0, I): a wrong drift scale shifts the
    mean along the whitened drift, a wrong noise scale or L^-1 for L^-T changes the
    covariance.  16384 draws; every check at 5 sigma (false alarm ~1e-5 for the 15 checks)."""
    v = get_variant(name)
    cell = (100.0, 0.25)
    n = 16384
    states, _ = exact_start(queue, Scene.cell(*cell), n, seed=13, precision=precision)
    params = _step_params(precision, dt_fixed=0.01 if v.precond else 1e-4)
    ens = Chains(queue, Scene.cell(*cell), StepBuild(v, precision), n, 21, params,
                 layout=Layout(split=True, walk_steps=1))
    ens.set_states(states)
    X = kernel_fields(ens)
    ens.advance(1)
    u = ens.prop.get().reshape(-1, n)[6:10].T.astype(np.float64)     # P_U .. P_U + 3
    dt = X["dt"][:, None]
    xi = np.einsum("nji,nj->ni", X["L"], u - dt * X["b"]) / np.sqrt(dt)
    se = 1.0 / np.sqrt(n)
    assert np.all(np.abs(xi.mean(axis=0)) < 5 * se), xi.mean(axis=0)
    drift = np.einsum("nji,nj->ni", X["L"], X["b"])
    if np.any(drift):
        d = drift / np.linalg.norm(drift, axis=1, keepdims=True)
        along = np.sum(xi * d, axis=1)          # 0 in distribution whatever the drift's size
        assert abs(along.mean()) < 5 * se, along.mean()
    C = np.cov(xi.T)
    off = C - np.diag(np.diag(C))
    assert np.all(np.abs(np.diag(C) - 1) < 5 * np.sqrt(2.0) * se), np.diag(C)
    assert np.all(np.abs(off) < 5 * se), off


#: the expected-value weight a = min(1, alpha) of each proposal (kernels/chain/state.h) against the oracle's:
#: the tolerance is the fixed point's rounding (2^-17) plus WEIGHT_TOL[precision] for the rounding of
#: ln alpha (measured maxima in the comments: python tests/test_oracle.py prints them)
WEIGHT_TOL = {"f64": 1e-6,      # 0 beyond the fixed point's 7.63e-6 (= 2^-17)
              "f32": 2e-2}      # 8.4e-3 (full, g = 1e4, r_a = 0.025): ln alpha holds b (see FACTOR["log_q"])
#: every Hastings variant in float64 on both cells, in float32 on the narrower one (where its weights
#: are least accurate); metropolis-T1 at g = 100, r_a = 0.25 only: at g = 1e4, r_a = 0.025 the step of
#: PARAMS leaves the lobe and fewer than 1 % of its proposals are valid in another bin
WEIGHT_CASES = ([pytest.param(v, c, "f64", id=f"{v}-f64-g{c[0]:g}-ra{c[1]:g}")
                 for v in ("full", "nodiv", "nograd", "metropolis", "vardt-T1", "full-fixdt") for c in TWO_CELLS]
                + [pytest.param(v, TWO_CELLS[1], "f32", id=f"{v}-f32")
                   for v in ("full", "nodiv", "nograd", "metropolis", "vardt-T1", "full-fixdt")]
                + [pytest.param("metropolis-T1", TWO_CELLS[0], p, id=f"metropolis-T1-{p}") for p in ("f64", "f32")])


def expected_weights(queue, name, cell, precision):
    """One split step of N_STATES chains, one chain per group: each chain's bin before, its
    proposal X' (valid or not, its bin, its coin), whether it moved there, and the
    expected-value histogram row of its step (in EV_UNIT-ths)."""
    v = get_variant(name)
    states = _states(queue, cell, precision)
    n = len(states)
    ens = Chains(queue, Scene.cell(*cell), StepBuild(v, precision), n, 5, _step_params(precision), groups=n,
                 layout=Layout(split=True, walk_steps=1))
    ens.set_states(states)
    X, bin_old = kernel_fields(ens)["X"], ens.bins.get().astype(np.int64)
    ens.advance(1)
    ens.flush()
    prop = ens.prop.get().reshape(N_PROPOSAL_FIELDS, n).astype(np.float64)
    Xn = prop[PROPOSAL["V1"]:PROPOSAL["W"] + 3].T
    moved = np.all(kernel_fields(ens)["X"] == Xn, axis=1)
    return dict(v=v, X=X, Xn=Xn, bin_old=bin_old, bin_new=prop[PROPOSAL["BIN"]].astype(np.int64),
                valid=prop[PROPOSAL["VALID"]] != 0, u_acc=prop[PROPOSAL["UACC"]], moved=moved,
                rows=ens.expected_units_by_group.astype(np.int64), nan=ens.statistics()["nan_count"])


@pytest.mark.parametrize("name, cell, precision", WEIGHT_CASES)
def test_expected_value_weights_are_the_oracles_acceptance_probabilities(queue, name, cell, precision):
    """Each step's row of the expected-value histogram holds 1 - a at the bin of X and a at the
    bin of X' (EV_UNIT in all), a = min(1, alpha) from the oracle's ln I and proposal densities
    at X and X'; an invalid proposal adds nothing at its bin; and the coin agrees: the chain
    moved exactly where u < a.  A weight put on the wrong bin, a from the unclipped ratio, or
    the current state's bin for the proposal's fails here."""
    e = expected_weights(queue, name, cell, precision)
    rows, n = e["rows"], len(e["X"])
    assert e["nan"] == 0
    assert np.all(rows.sum(axis=1) == EV_UNIT) and np.all(rows >= 0)
    idx = np.arange(n)
    off = rows.copy()
    off[idx, e["bin_old"]] = 0
    valid = e["valid"]
    off[idx[valid], e["bin_new"][valid]] = 0
    assert not off.any(), "weight outside the bins of X and X'"
    assert np.all(rows[~valid, e["bin_old"][~valid]] == EV_UNIT), "an invalid proposal got weight"
    # a from the oracle, for the valid proposals whose bin differs from that of X
    two = valid & (e["bin_new"] != e["bin_old"])
    assert two.sum() > n // 4
    w = rows[idx[two], e["bin_new"][two]] / EV_UNIT
    X, Xn = e["X"][two], e["Xn"][two]
    pre = _oracle(X, cell, e["v"], precision)
    pre_n = _oracle(Xn, cell, e["v"], precision)
    log_alpha = (pre_n["log_i"] - pre["log_i"]) + oracle.log_q(pre_n, Xn, X) - oracle.log_q(pre, X, Xn)
    a = np.minimum(1.0, np.exp(np.asarray(log_alpha, np.float64)))
    err = np.abs(w - a)
    print(f"{name} {precision} g={cell[0]:g} ra={cell[1]:g}: {two.sum()} weights, max |w - a| {err.max():.3g}, "
          f"mean a {a.mean():.3f}")
    assert err.max() <= 2.0 ** -17 + WEIGHT_TOL[precision], f"max |w - a| = {err.max():.3g} (state {np.argmax(err)})"
    # the coin: moved where u < a, up to the rounding of both
    u = e["u_acc"][two]
    clear = np.abs(u - a) > 2.0 ** -16 + WEIGHT_TOL[precision]
    assert np.array_equal(e["moved"][two][clear], (u < a)[clear])
