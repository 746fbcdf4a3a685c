"""Vehicle models (SPEC 3.1): α–L vs two unicycles, RK4 vs DOP853, certified bounds, user models."""

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from helpers import DT, TRIGGER_KINDS, make_scenario, make_trigger, run, trajectory, tx_log
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from vnsim.channel import GilbertElliott, Ideal
from vnsim.codec import BoxQuantizer
from vnsim.dynamics import AlphaL, ErrorBound, Linear, TwoUnicycles, VehicleModel
from vnsim.dynamics.base import ModelMath
from vnsim.dynamics.unicycles import relative_pose

DEG = math.pi / 180


def closed_form_exact_feedback(m, t):
    """With α̂ = α, eq:closed-loop is dL/dt = K_L (L_d − L), dα/dt = K_α (α_d − α)."""
    return (m.Ld + (m.L0 - m.Ld) * np.exp(-m.K_L * t),
            m.alphad + (m.alpha0 - m.alphad) * np.exp(-m.K_alpha * t))


# --- α–L vs two unicycles -----------------------------------------------------------------------

@pytest.mark.parametrize("params", [
    dict(),
    dict(L0=8.0, alpha0=40 * DEG, kv=0.5, kw=1.0),
    dict(L0=3.0, alpha0=-10 * DEG, alphad=-30 * DEG, K_L=2.0),
])
@pytest.mark.parametrize("cls", [AlphaL, TwoUnicycles])
def test_exact_feedback_matches_closed_form(cls, params):
    """Integrate each model with α̂ = α (DOP853) and compare L(t), α(t) with the closed form."""
    m = cls(**params)

    def f(t, x):
        x = x[None, :]
        return m.rhs(x, m.measured(x), np.zeros((1, 2)))[0]

    t = np.linspace(0.0, 5.0, 101)
    sol = solve_ivp(f, (0, 5.0), m.initial_state(), method="DOP853", rtol=1e-11, atol=1e-12, t_eval=t)
    out = m.outputs(sol.y.T)
    L, a = closed_form_exact_feedback(m, t)
    np.testing.assert_allclose(out[:, 0], L, atol=1e-7)
    np.testing.assert_allclose(out[:, 1], a, atol=1e-7)


@settings(max_examples=100)
@given(
    L=st.floats(0.5, 30.0), alpha=st.floats(-1.4, 1.4), ahat=st.floats(-1.5, 1.5), phi=st.floats(-1.0, 1.0),
    th1=st.floats(-3.0, 3.0), n1=st.floats(-0.5, 0.5), n2=st.floats(-0.5, 0.5),
)
def test_unicycle_kinematics_give_alpha_L_closed_loop(L, alpha, ahat, phi, th1, n1, n2):
    """d/dt of (L, α) computed from the poses under the unicycle rhs equals eq:closed-loop, any α̂, n."""
    uni, red = TwoUnicycles(), AlphaL()
    # build poses with the given (L, α, φ): line of sight β = θ1 − α, follower front F = P1 − L e^{iβ}
    beta = th1 - alpha
    fx, fy = -L * math.cos(beta), -L * math.sin(beta)
    th2 = beta - phi
    x = np.array([[0.0, 0.0, th1, fx - uni.d * math.cos(th2), fy - uni.d * math.sin(th2), th2]])
    Lx, ax, phix = relative_pose(*x[0], uni.d)
    assert (Lx, ax, phix) == pytest.approx((L, alpha, phi), abs=1e-9)
    xh, w = np.array([[ahat]]), np.array([[n1, n2]])
    v = uni.rhs(x, xh, w)
    h = 1e-6
    dL, da = [(a - b) / (2 * h) for a, b in zip(uni.outputs(x + h * v)[0], uni.outputs(x - h * v)[0])]
    ref = red.rhs(np.array([[L, alpha]]), xh, w)[0]
    assert dL == pytest.approx(ref[0], abs=1e-5 * (1 + abs(ref[0])))
    assert da == pytest.approx(ref[1], abs=1e-5 * (1 + abs(ref[1])))


def test_alpha_L_and_unicycles_agree_in_engine():
    """Same scenario, same draws: with the real channel (R̄ = 4, losses) both models give the same L, α."""
    out = []
    for cls in (AlphaL, TwoUnicycles):
        scn = make_scenario(cls(), GilbertElliott(), make_trigger("self-markov"), runs=1, horizon=2.0, seed=4)
        s = run(scn)
        m = cls()
        traj = trajectory(s)
        out.append((m.outputs(traj.stack(m.state_names)), traj["alpha_hat"], tx_log(s)))
    (o1, h1, tx1), (o2, h2, tx2) = out
    assert len(tx1) == len(tx2) and np.array_equal(tx1.R, tx2.R)  # same R_k
    np.testing.assert_allclose(o1, o2, atol=1e-7)
    np.testing.assert_allclose(h1, h2, atol=1e-7)


def test_alpha_L_and_unicycles_agree_exact_feedback():
    """Ideal channel, 30 packets, periodic 0.01 s: both models follow the closed form of α̂ = α."""
    t = np.arange(1001) * DT
    for cls in (AlphaL, TwoUnicycles):
        m = cls()
        scn = make_scenario(m, Ideal(packets=30), make_trigger("periodic", period=0.01),
                            BoxQuantizer(packets=30),
                            runs=1, horizon=1.0)
        out = m.outputs(trajectory(run(scn)).stack(m.state_names))
        L, a = closed_form_exact_feedback(m, t)
        np.testing.assert_allclose(out[:, 0], L, atol=1e-6)
        np.testing.assert_allclose(out[:, 1], a, atol=1e-6)


# --- RK4 (reference engine) vs DOP853 ----------------------------------------------------------------

def augmented_rhs(m):
    def f(t, z):
        x, xh = z[None, :2], z[None, 2:]
        return np.concatenate([m.rhs(x, xh, np.zeros((1, 2)))[0], m.predictor(x, xh)[0]])
    return f


def dop853(m, z0, t0, t1, t_eval):
    sol = solve_ivp(augmented_rhs(m), (t0, t1), z0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=t_eval)
    return sol.y.T


def test_rk4_vs_dop853_single_transmission():
    """Only t = 0 transmits (period 100 s); after the jump (x, α̂) is an autonomous ODE."""
    m = AlphaL()
    scn = make_scenario(m, Ideal(), make_trigger("periodic", period=100.0), runs=1, horizon=2.0)
    traj = trajectory(run(scn))
    # α(0) = −π/6 in the box 0 ± π/2 with 16 cells of width π/16: s = 1/3, cell 5, centre −π/2 + 5.5 π/16
    ahat0 = -math.pi / 2 + 5.5 * math.pi / 16
    assert traj["alpha_hat"][0] == pytest.approx(ahat0, abs=1e-15)
    t = traj.t
    np.testing.assert_array_equal(t, np.arange(len(t)) * DT)
    ref = dop853(m, [m.L0, m.alpha0, ahat0], 0.0, 2.0, t)
    np.testing.assert_allclose(traj.stack(["L", "alpha", "alpha_hat"]), ref, atol=1e-9)
    # and α̂ is the predictor's closed form α̂(t) = α_d + (α̂0 − α_d) e^{−t}
    np.testing.assert_allclose(traj["alpha_hat"], m.alphad + (ahat0 - m.alphad) * np.exp(-t), atol=1e-11)


def test_rk4_vs_dop853_periodic_off_grid():
    """Period 0.2345 s (off the dt grid: the engine takes partial steps). With 30 packets the jump is
    α̂(t_k^+) = α(t_k) up to U_k 2^−30 < 3e-9, reproduced here segment by segment."""
    m = AlphaL()
    T, period = 2.0, 0.2345
    scn = make_scenario(m, Ideal(packets=30), make_trigger("periodic", period=period),
                        BoxQuantizer(packets=30),
                        runs=1, horizon=T)
    s = run(scn)
    traj = trajectory(s)
    t_grid = traj.t
    tk = period * np.arange(9)  # 8 · 0.2345 = 1.876 < 2
    np.testing.assert_allclose(tx_log(s).t, tk, atol=1e-12)
    ref = np.full((len(t_grid), 3), np.nan)
    z = np.array([m.L0, m.alpha0, m.alpha0])
    for k, t0 in enumerate(tk):
        t1 = tk[k + 1] if k + 1 < len(tk) else T
        sel = (t_grid >= t0 - 1e-12) & (t_grid <= t1 + 1e-12)
        sol = solve_ivp(augmented_rhs(m), (t0, t1), z, method="DOP853", rtol=1e-10, atol=1e-12,
                        dense_output=True)
        ref[sel] = sol.sol(t_grid[sel]).T
        z = sol.y[:, -1].copy()
        z[2] = z[1]  # the jump at t_{k+1}
    np.testing.assert_allclose(traj.stack(["L", "alpha", "alpha_hat"]), ref, atol=1e-7)


# --- certified error bound derived from the gains -------------------------------------------------------

@pytest.mark.parametrize("cls", [AlphaL, TwoUnicycles])
@pytest.mark.parametrize("kv, kw, M, L_min, expected", [
    (0.8, 2.2, 0.0, 1.0, 3.0),     # the paper: 2.2 + 0.8
    (0.5, 1.0, 0.0, 1.0, 1.5),
    (-0.5, 1.0, 0.0, 1.0, 1.5),    # |kv| + |kw|
    (0.5, 1.0, 0.2, 2.0, 1.6),     # + M / L_min
    (0.8, 2.2, 0.3, 0.5, 3.6),
])
def test_certified_L_e_from_gains(cls, kv, kw, M, L_min, expected):
    b = cls(kv=kv, kw=kw, M=M, L_min=L_min).error_bound()
    assert b.L_e == pytest.approx(expected, rel=1e-14)
    assert (b.L_x, b.L_w, b.w1, b.w2, b.M) == (0.0, 1.0, 1.0, 1.0, M)


def test_engine_box_grows_with_derived_L_e():
    """With everything lost (a fade), U_k = U0 e^{L_e t_k} with L_e = |kv| + |kw| = 1.5 here, not 3."""
    m = AlphaL(kv=0.5, kw=1.0)
    scn = make_scenario(m, Ideal(fades=((0.0, 5.0),)), make_trigger("periodic", period=0.1), runs=1,
                        horizon=1.0)
    s = run(scn)
    tx = tx_log(s)
    np.testing.assert_allclose(tx.U_before, np.pi / 2 * np.exp(1.5 * tx.t), rtol=1e-12)


@settings(max_examples=300)
@given(
    L=st.floats(1.0, 50.0), alpha=st.floats(-1.56, 1.56), e=st.floats(-1.0, 1.0), n1=st.floats(-1, 1),
    n2=st.floats(-1, 1), kv=st.floats(-2, 2), kw=st.floats(-3, 3), M=st.sampled_from([0.0, 0.1, 0.5]),
)
def test_alpha_L_bound_is_honest(L, alpha, e, n1, n2, kv, kw, M):
    """Assumption 2: |de/dt| <= L_e |e| + L_w |n| for L >= L_min, |n| <= M."""
    m = AlphaL(kv=kv, kw=kw, M=M, L_min=1.0)
    x, xh = np.array([[L, alpha]]), np.array([[alpha - e]])
    w = np.array([[n1, n2]]) * M
    de = m.rhs(x, xh, w)[0, 1] - m.predictor(x, xh)[0, 0]
    b = m.error_bound()
    assert abs(de) <= b.L_e * abs(e) + b.L_w * M + 1e-12


@given(
    x=st.lists(st.floats(-5, 5), min_size=2, max_size=2),
    xh=st.lists(st.floats(-5, 5), min_size=2, max_size=2),
    w=st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=2),
)
def test_linear_bound_is_honest(x, xh, w):
    m = Linear(M=0.3)
    X, XH, W = np.array([x]), np.array([xh]), np.array([w])
    de = m.rhs(X, XH, W) - m.predictor(X, XH)
    b = m.error_bound()
    assert b.L_e == 2.0  # ‖[[0, 1], [−1, −1]]‖_∞ = 2
    assert np.abs(de).max() <= b.L_e * np.abs(X - XH).max() + b.L_w * 0.3 + 1e-12


# --- models added without engine changes --------------------------------------------------------------------

def test_linear_exact_feedback_matches_expm():
    """Ideal channel, 30 packets: e = x − x̂ stays ~1e-9, so x(t) = e^{(A − BK) t} x0."""
    m = Linear()
    scn = make_scenario(m, Ideal(packets=30), make_trigger("periodic", period=0.1),
                        BoxQuantizer(packets=30, U0=2.0),
                        runs=1, horizon=3.0)
    s = run(scn)
    assert s.saturations == 0 and s.failed_runs == 0
    x = trajectory(s).stack(m.state_names)
    Acl = np.array(m.A) - np.array(m.B) @ np.array(m.K)
    for i in range(0, len(x), 100):
        np.testing.assert_allclose(x[i], expm(Acl * i * DT) @ np.array(m.x0), atol=1e-7)


@pytest.mark.parametrize("kind", TRIGGER_KINDS)
def test_linear_converges_over_real_channel(kind):
    m = Linear()
    s = run(make_scenario(m, GilbertElliott(), make_trigger(kind), BoxQuantizer(U0=2.0), runs=2, horizon=3.0))
    assert s.failed_runs == 0 and s.saturations == 0
    assert np.abs(np.concatenate([s.final_min, s.final_max])).max() < 0.2  # |x0| = 1, e^{−3} ≈ 0.05


def _scalar_rhs(x, xh, w, p, out):
    out[0] = p[0] * x[0] - p[1] * xh[0] + w[0]


def _scalar_predictor(x, xh, p, out):
    out[0] = (p[0] - p[1]) * xh[0]


def _scalar_identity(x, p, out):
    out[0] = x[0]


def _scalar_channel_state(x, p):
    return 4.0 + np.abs(x[0]), np.where(x[0] == x[0], 0.0, 0.0)


@dataclass(frozen=True)
class Scalar(VehicleModel):
    """A model written here, as a user would: dx/dt = a x − k x̂ + w, predictor dx̂/dt = (a − k) x̂.

    Its math follows the rules of vnsim.dynamics.base: component-major functions on the
    constants p = (a, k), so both engines (the compiled one too) run it without an edit.
    """

    a: float = 0.5
    k: float = 2.0
    x0: float = 1.0
    M: float = 0.0
    state_names = ("x",)
    state_units = ("m",)
    output_names = ("x",)
    output_units = ("m",)
    tx_names = ("x",)
    tx_units = ("m",)
    n_dist = 1
    math = ModelMath(rhs=_scalar_rhs, predictor=_scalar_predictor, measured=_scalar_identity,
                     outputs=_scalar_identity, channel_state=_scalar_channel_state)

    @property
    def n_tx(self):
        return 1

    def params(self):
        return np.array([self.a, self.k])

    def initial_state(self):
        return np.array([self.x0])

    def initial_estimate(self):
        return np.zeros(1)

    @property
    def setpoint(self):
        return np.zeros(1)

    def error_bound(self):
        return ErrorBound(L_e=abs(self.a), M=self.M)  # de/dt = a e + w


def test_user_model_runs_through_engine():
    m = Scalar()
    scn = make_scenario(m, Ideal(packets=30), make_trigger("periodic", period=0.05),
                        BoxQuantizer(packets=30, U0=2.0),
                        runs=1, horizon=2.0)
    traj = trajectory(run(scn))
    np.testing.assert_allclose(traj["x"], np.exp(-1.5 * traj.t), atol=1e-7)  # x0 e^{(a − k) t}


@pytest.mark.parametrize("kind", TRIGGER_KINDS)
def test_user_model_over_real_channel(kind):
    m = Scalar(M=0.02)
    s = run(make_scenario(m, GilbertElliott(), make_trigger(kind), BoxQuantizer(U0=2.0), runs=2, horizon=2.0))
    assert s.failed_runs == 0 and s.saturations == 0
    assert max(abs(s.final_min[0]), abs(s.final_max[0])) < 0.2  # e^{−3} ≈ 0.05 plus noise
