"""The actor-critic: bounded drive, policy gradient, critic TD(lambda)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from snakecpg.learning.learner.actor_critic import (
    DRIVE_CEILING,
    ActorCritic,
    CriticConfig,
    GaussianGridBasis,
    LearnerConfig,
    bound_drive,
)

drives = st.floats(-5.0, 5.0, allow_nan=False)
bands = st.tuples(st.floats(0.0, 0.9), st.floats(0.02, 1.0)).map(lambda t: (t[0], t[0] + t[1]))


@given(left=drives, right=drives, band=bands)
def test_bound_drive_properties(left, right, band):
    lo, hi = band
    bl, br, shifted = bound_drive(left, right, lo, hi)
    tol = 1e-9
    assert lo - tol <= bl <= hi + tol and lo - tol <= br <= hi + tol
    # The steering direction is never lost: the bounded difference has the sign of the input's.
    if abs(left - right) > 1e-9:
        assert np.sign(bl - br) == np.sign(left - right)
    # The difference is kept up to the band's width.
    assert abs(bl - br) == pytest.approx(min(abs(left - right), hi - lo), abs=1e-9)
    # Inside the band nothing changes; the common part moves only when it must. (Exactly on the
    # band's edge, rounding in lo + |d| can flag a shift of zero: the margin keeps off the edge.)
    margin = 1e-9
    if lo + margin <= left <= hi - margin and lo + margin <= right <= hi - margin:
        assert (bl, br) == pytest.approx((left, right)) and not shifted
    if not shifted:
        assert bl + br == pytest.approx(left + right, abs=1e-9)


def log_density(agent: ActorCritic, features, u, weights):
    """ln pi(u | s) of eq. (10) around the bounded mean, for actor weights ``weights``."""
    saved = agent.weights.copy()
    agent.weights[:] = weights
    mean_l, mean_r = agent.mean_drive(features[0])
    bl, br = mean_l, mean_r  # inside the band the bound is the identity
    agent.weights[:] = saved
    s = agent.cfg.sigma
    return -((u[0] - bl) ** 2 + (u[1] - br) ** 2) / (2 * s * s)


@settings(deadline=None)
@given(
    weights=st.tuples(st.floats(-0.005, 0.005), st.floats(-0.005, 0.005), st.floats(-0.1, 0.1)),
    s1_deg=st.floats(-14.9, 14.9),
    seed=st.integers(0, 2**16),
)
def test_actor_eligibility_is_the_log_likelihood_gradient(weights, s1_deg, seed):
    """Eq. (6): inside the drive band the trace increment equals d ln pi / dw (finite differences),
    for any weights and heading error (inside the s1 saturation) that keep the mean in the band."""
    cfg = LearnerConfig(
        drive_rule="paper", gamma=0.0, lam=0.0, critic_lr=0.0, actor_lr=0.0, actor_bias_lr=0.0
    )
    agent = ActorCritic(cfg, np.random.default_rng(seed))
    agent.weights[:] = weights
    features = np.array([math.radians(s1_deg), 1.0, 10.0, 10.0])
    mean = np.array(agent.mean_drive(features[0]))
    assume(np.all((mean > cfg.drive_min + 1e-6) & (mean < cfg.drive_max - 1e-6)))
    agent.act(features)
    u = agent._noise + mean
    agent.learn(0.0, features)
    # Central differences: exact for the quadratic ln pi up to rounding (a one-sided difference is
    # off by eps * s1^2 / (2 sigma^2), over 1e-3 at s1 = 9 deg).
    eps = 1e-6
    numeric = []
    for k in range(3):
        w_plus, w_minus = np.array(weights, dtype=float), np.array(weights, dtype=float)
        w_plus[k] += eps
        w_minus[k] -= eps
        diff = log_density(agent, features, u, w_plus) - log_density(agent, features, u, w_minus)
        numeric.append(diff / (2 * eps))
    assert np.allclose(agent.actor_trace, numeric, rtol=1e-4, atol=1e-3)


def test_saturated_policy_still_learns():
    """With the mean far outside the band the noise still reaches the CPG, and the eligibility is
    not zero (a straight-through gradient): a wrong-sign policy can be unlearned."""
    cfg = LearnerConfig()
    agent = ActorCritic(cfg, np.random.default_rng(0))
    agent.weights[:] = (0.05, -0.05, 0.0)
    s = np.array([math.radians(170.0), 1.0, 10.0, 10.0])
    u_l, u_r = agent.act(s)
    # The mean drives at the band's two ends, the noise on top, inside the noisy drive's clip (the
    # default band's top is the clip's, where the noise is cut off above).
    assert u_r == pytest.approx(cfg.drive_min + agent._noise[1])
    assert u_l == pytest.approx(min(cfg.drive_max + agent._noise[0], DRIVE_CEILING))
    agent.learn(0.0, s)
    assert np.all(agent.actor_trace[:2] != 0)


finite = st.floats(-1e6, 1e6, allow_nan=False)


@given(
    s=st.tuples(finite, finite, finite, finite),
    centres=st.tuples(st.integers(2, 16), st.integers(1, 7), st.integers(1, 7), st.integers(1, 7)),
    width=st.floats(0.2, 3.0),
)
def test_basis_is_normalised_everywhere(s, centres, width):
    """The grid's activations are non-negative and sum to 1 for any features and any grid."""
    n1, n2, n3, n4 = centres
    cfg = CriticConfig(s1_centres=n1, s2_centres=n2, s3_centres=n3, s4_centres=n4, width=width)
    phi = GaussianGridBasis(cfg)(np.array(s))
    assert phi.shape == (n1 * n2 * n3 * n4 + 1,) and np.all(np.isfinite(phi))
    assert np.all(phi[:-1] >= 0) and phi[:-1].sum() == pytest.approx(1.0)
    assert phi[-1] == 1.0


def test_basis_is_normalised_and_has_a_bias():
    basis = GaussianGridBasis(CriticConfig())
    phi = basis(np.array([0.1, 1.2, 12.0, 14.0]))
    assert phi.shape == (12 * 5 * 5 * 5 + 1,)
    assert phi[:-1].sum() == pytest.approx(1.0)
    assert phi[-1] == 1.0
    # s2..s4 far outside their ranges are clipped, not extrapolated.
    assert np.allclose(basis(np.array([0.3, 99.0, 999.0, 999.0])), basis(np.array([0.3, 3.0, 30.0, 30.0])))
    # s1 is an angle: just left and just right of 180 deg are neighbours.
    a = basis(np.array([math.pi - 0.01, 1.0, 10.0, 10.0]))
    b = basis(np.array([-math.pi + 0.01, 1.0, 10.0, 10.0]))
    assert np.allclose(a, b, atol=1e-3)


def test_critic_learns_the_discounted_value_of_a_constant_reward():
    cfg = LearnerConfig(actor_lr=0.0, actor_bias_lr=0.0, gamma=0.98)  # a 50-step horizon: 3000 steps suffice
    agent = ActorCritic(cfg, np.random.default_rng(0))
    s = np.array([0.0, 1.0, 10.0, 10.0])
    for _ in range(3000):
        agent.act(s)
        agent.learn(0.2, s)
    agent.act(s)
    assert agent.value == pytest.approx(0.2 / (1 - cfg.gamma), rel=0.02)


def test_frozen_learner_changes_nothing():
    agent = ActorCritic(LearnerConfig(learning=False), np.random.default_rng(0))
    s = np.array([0.5, 1.0, 10.0, 10.0])
    for _ in range(100):
        agent.act(s)
        agent.learn(1.0, s)
    assert not agent.weights.any() and not agent.critic_weights.any()


def test_actor_follows_the_td_error():
    """A reward equal to the applied left drive teaches the policy to push the left drive to the top
    of the band (through w1 and/or w3) while the right drive stays below it (eq. (8) alone: no bound
    on the steering gain)."""
    cfg = LearnerConfig(actor_lr=1e-4, actor_bias_lr=1e-4, critic_lr=0.05, steering_gain_max=0.0)
    agent = ActorCritic(cfg, np.random.default_rng(3))
    s = np.array([math.radians(10.0), 1.0, 10.0, 10.0])
    for _ in range(5000):
        u_l, _ = agent.act(s)
        agent.learn(u_l, s)  # reward = applied left drive
    left, right, _ = bound_drive(*agent.mean_drive(s[0]), cfg.drive_min, cfg.drive_max)
    assert left == pytest.approx(cfg.drive_max, abs=0.01)
    assert left - right > 0.1


def _constant_delta_weights(baseline_steps: float, n: int = 2000) -> np.ndarray:
    """Actor weights after n steps whose TD error is a constant 1 (a critic that never learns and
    a reward of 1 every step): any movement is the noise's random walk scaled by delta."""
    cfg = LearnerConfig(
        drive_rule="paper",  # eq. (8) for w3 as well
        critic_lr=0.0,
        actor_lr=1e-6,
        actor_bias_lr=1e-6,
        actor_delta_baseline_steps=baseline_steps,
        actor_bias_delta_baseline_steps=None,
    )
    agent = ActorCritic(cfg, np.random.default_rng(3))
    s = np.array([math.radians(10.0), 1.0, 10.0, 10.0])
    for _ in range(n):
        agent.act(s)
        assert agent.learn(1.0, s) == pytest.approx(1.0)
    return agent.weights.copy()


def test_delta_baseline_removes_a_constant_critic_error():
    """A critic that is off by a constant (before it has learned the reward's level, or after a
    friction change) makes delta one-signed; eq. (8) then random-walks the actor with that offset.
    The baseline subtracts delta's running mean, so the walk shrinks to the part left in the first
    ~baseline_steps steps (measured: over 10x smaller)."""
    plain = np.abs(_constant_delta_weights(0.0))
    based = np.abs(_constant_delta_weights(20.0))
    assert plain.max() > 1e-3
    assert based.max() < 0.1 * plain.max()


def test_delta_baseline_is_the_previous_running_mean():
    """The actor's delta is delta minus the running mean *before* this step (so independent of this
    step's noise); the critic's update uses delta itself."""
    cfg = LearnerConfig(
        drive_rule="paper",
        critic_lr=0.0,
        actor_lr=1.0,
        actor_bias_lr=1.0,
        actor_delta_baseline_steps=4.0,
        actor_bias_delta_baseline_steps=10.0,
        steering_gain_max=0.0,
        common_drive_projection=False,  # steps of this size would be clipped to the band
    )
    agent = ActorCritic(cfg, np.random.default_rng(0))
    s = np.array([math.radians(10.0), 1.0, 10.0, 10.0])
    mean = bias_mean = 0.0
    seen = 1
    for r in (2.0, -1.0, 0.5, 3.0):
        before = agent.weights.copy()
        agent.act(s)
        delta = agent.learn(r, s)
        expected = np.array([delta - mean, delta - mean, delta - bias_mean]) * agent.actor_trace
        assert agent.weights - before == pytest.approx(expected)
        mean += (delta - mean) / 4.0
        bias_mean += (delta - bias_mean) / min(seen, 10.0)  # w3's starts as the plain mean
        seen += 1


def _weights_after(cfg: LearnerConfig, n: int = 500) -> np.ndarray:
    agent = ActorCritic(cfg, np.random.default_rng(5))
    s = np.array([math.radians(10.0), 1.0, 10.0, 10.0])
    for i in range(n):
        agent.act(s)
        agent.learn(math.sin(0.1 * i) + 0.3, s)
    return agent.weights.copy()


def test_w3s_own_baseline_changes_only_w3_and_none_for_both_is_the_papers_rule_bit_for_bit():
    """0 for both baselines (the paper's rule) gives the same weights to the last bit as 0 with w3
    sharing it (None, the default); an own baseline changes only w3."""
    base = {"critic_lr": 0.01, "actor_lr": 1e-7, "actor_bias_lr": 1e-7, "steering_gain_max": 0.0}
    off = _weights_after(
        LearnerConfig(
            drive_rule="paper", **base, actor_delta_baseline_steps=0.0, actor_bias_delta_baseline_steps=0.0
        )
    )
    off_shared = _weights_after(
        LearnerConfig(
            drive_rule="paper", **base, actor_delta_baseline_steps=0.0, actor_bias_delta_baseline_steps=None
        )
    )
    assert off.tobytes() == off_shared.tobytes()
    shared = _weights_after(LearnerConfig(drive_rule="paper", **base, actor_bias_delta_baseline_steps=None))
    own = _weights_after(LearnerConfig(drive_rule="paper", **base, actor_bias_delta_baseline_steps=200.0))
    assert own[:2].tobytes() == shared[:2].tobytes() and own[2] != shared[2]


def _w3_path(projection: bool, w3_start: float, reward_sign: float, n: int = 5000) -> np.ndarray:
    """w3 over n steps from ``w3_start``, with a reward that pays a lower (reward_sign -1) or a
    higher (+1) common drive at once, and the critic off; the band [0.35, 0.65] (the ideal plant's),
    whose edges the noisy drive reaches unclipped."""
    cfg = LearnerConfig(
        drive_rule="paper",  # eq. (8) for w3
        drive_max=0.65,
        critic_lr=0.0,
        actor_lr=0.0,
        actor_bias_lr=3e-5,
        actor_bias_lam=0.0,  # an immediate pay needs no trace: a clean climb
        actor_warmup_s=0.0,
        initial_weights=(0.0, 0.0, w3_start),
        common_drive_projection=projection,
    )
    agent = ActorCritic(cfg, np.random.default_rng(2))
    s = np.array([0.0, 1.0, 10.0, 10.0])
    path = []
    for _ in range(n):
        u_l, u_r = agent.act(s)
        agent.learn(reward_sign * (u_l + u_r), s)
        path.append(agent.weights[2])
    return np.array(path)


@pytest.mark.slow  # 2-4 s: the fast suite keeps its 3 minutes
def test_w3_is_projected_onto_the_band_and_comes_back_from_its_edge():
    """With the projection (opt-in) w3 never leaves [drive_min, drive_max] - drive_offset, pushed
    outward it sits at the edge, and when the floor then pays a lower drive it comes back down; the
    exact zero gradient (False, the default) leaves a w3 past the edge there for good."""
    cfg = LearnerConfig(drive_rule="paper", drive_max=0.65)  # _w3_path's band
    lo, hi = cfg.drive_min - cfg.drive_offset, cfg.drive_max - cfg.drive_offset
    up = _w3_path(True, 0.0, +1.0)
    assert up.max() <= hi and up.min() >= lo
    assert up[-1000:].min() > hi - 0.01  # sits at the edge (the noise nudges it off and back)
    down = _w3_path(True, hi, -1.0)
    assert down.min() >= lo and down[-1] < lo + 0.05  # came back across the whole band
    stuck = _w3_path(False, hi + 0.05, -1.0)
    assert (stuck == hi + 0.05).all()


def _delayed_pay_w3(seed: int, bias_steps: float | None, n: int = 20000) -> float:
    """w3 after n steps where the reward is the common exploration noise of the 30 steps before
    (a higher drive pays 0.1-3 s later, as the speed on a slippery floor does) and the critic is
    off (V = 0, so delta = r): the true gradient on w3 is positive."""
    cfg = LearnerConfig(
        drive_rule="paper",  # eq. (8) for w3
        critic_lr=0.0,
        actor_lr=0.0,
        actor_bias_lr=1e-8,
        actor_bias_delta_baseline_steps=bias_steps,
    )
    agent = ActorCritic(cfg, np.random.default_rng(seed))
    s = np.array([0.0, 1.0, 10.0, 10.0])
    past = np.zeros(30)
    for i in range(n):
        agent.act(s)
        past[i % 30] = agent._noise.sum()  # this step's common noise pays from the next step on
        agent.learn(float(past.sum() - past[i % 30]) / (29 * cfg.sigma), s)
    return float(agent.weights[2])


@pytest.mark.slow  # 3 x 20000 learner steps: make test-slow
def test_a_slow_baseline_lets_a_delayed_pay_reach_w3():
    """w3's trace spans about 100 steps; a baseline that forgets within 20 is built from deltas that
    the noise still in the trace has moved, so it cancels most of a delayed pay. The field's
    docstring estimates the share it cancels as sum_j b_j (0.99)^j: 84 % with the shared 20 steps,
    33 % with w3's own 200. Measured (w3 after 20000 steps, seeds 0-4): no baseline 0.0131-0.0151,
    own 200 steps 0.65-0.70 of that, the shared 20 steps 0.0020-0.0024 (3.9-4.5x less than own)."""
    none = _delayed_pay_w3(0, 0.0)
    own = _delayed_pay_w3(0, 200.0)
    shared = _delayed_pay_w3(0, None)
    assert none > 0.0
    assert 0.55 < own / none < 0.8  # the estimate: 0.67
    assert own > 3.0 * abs(shared)  # the estimate: 0.67 / 0.16 = 4.2


def test_policy_s1_is_a_circular_mean():
    """With s1_average_steps n the policy acts on the circular mean of the last n s1 values: across
    the +-180 deg wrap it stays near 180 deg (an arithmetic mean would give 0), and it forgets values
    older than n steps."""
    agent = ActorCritic(LearnerConfig(s1_average_steps=4), np.random.default_rng(0))
    for deg in (179.0, -179.0, 179.0):
        got = agent.policy_s1(math.radians(deg))
    assert abs(abs(math.degrees(got)) - 180.0) < 1.0
    for _ in range(4):
        got = agent.policy_s1(math.radians(10.0))
    assert math.degrees(got) == pytest.approx(10.0)
    plain = ActorCritic(LearnerConfig(), np.random.default_rng(0))
    assert plain.policy_s1(0.123) == 0.123


def test_speed_basis_off_is_the_papers_critic_and_on_adds_a_normalised_block():
    """speed_centres 0 (the default) gives exactly the grid and the bias, ignoring s5; n > 0 puts n
    normalised Gaussians over s5 between them, peaked where s5 is and clipped to the range."""
    off = GaussianGridBasis(CriticConfig())
    s = np.array([0.2, 1.0, 12.0, 9.0, 0.8])
    assert np.array_equal(off(s), off(s[:4]))
    on = GaussianGridBasis(CriticConfig(speed_centres=7, speed_range_mps=(-1.0, 2.0)))
    phi = on(s)
    grid = off(s)
    assert phi.shape == (grid.size + 7,)
    assert np.array_equal(phi[: grid.size - 1], grid[:-1]) and phi[-1] == 1.0
    speed = phi[grid.size - 1 : -1]
    assert speed.sum() == pytest.approx(1.0) and np.all(speed > 0)
    centres = np.linspace(-1.0, 2.0, 7)
    for v in (-0.9, 0.0, 0.55, 1.5, 1.95):
        block = on(np.array([0.2, 1.0, 12.0, 9.0, v]))[grid.size - 1 : -1]
        assert centres[np.argmax(block)] == pytest.approx(centres[np.argmin(np.abs(centres - v))])
    hi = on(np.array([0.2, 1.0, 12.0, 9.0, 2.0]))
    assert np.array_equal(on(np.array([0.2, 1.0, 12.0, 9.0, 50.0])), hi)


@pytest.mark.parametrize(
    "bad", [{"speed_centres": 1}, {"speed_centres": -2}, {"speed_range_mps": (1.0, 1.0)}]
)
def test_speed_basis_config_is_checked(bad):
    with pytest.raises(ValueError):
        CriticConfig(**bad)


def test_w3_can_have_its_own_trace_decay():
    """actor_bias_lam: w3's eligibility decays by gamma * actor_bias_lam, w1 and w2's by gamma *
    lam; None (the default) is the paper's one trace for all three."""

    class Silent:
        def standard_normal(self, n):
            return np.zeros(n)

    s = np.array([0.2, 1.0, 10.0, 10.0])
    for bias_lam, expect in ((None, 0.5), (0.9, 0.9)):
        cfg = LearnerConfig(lam=0.5, actor_bias_lam=bias_lam)
        agent = ActorCritic(cfg, np.random.default_rng(1))
        agent.act(s)
        agent.learn(0.1, s)
        first = agent.actor_trace.copy()
        assert np.all(first != 0)
        agent.rng = Silent()  # no noise: this step adds nothing to the traces
        agent.act(s)
        agent.learn(0.1, s)
        decay = agent.actor_trace / first
        assert decay == pytest.approx([cfg.gamma * 0.5, cfg.gamma * 0.5, cfg.gamma * expect])
    with pytest.raises(ValueError, match="actor_bias_lam"):
        LearnerConfig(actor_bias_lam=1.5)


def test_w3_lambda_equal_to_the_shared_one_is_the_papers_single_trace_exactly():
    """configs/first-model.toml writes actor_bias_lam = lam for the paper's one trace (TOML has no
    None): the weights must come out bit for bit as with None."""
    s = np.array([0.2, 1.0, 10.0, 10.0])
    one = ActorCritic(
        LearnerConfig(lam=0.9, actor_bias_lam=None, actor_warmup_s=0.0), np.random.default_rng(3)
    )
    same = ActorCritic(
        LearnerConfig(lam=0.9, actor_bias_lam=0.9, actor_warmup_s=0.0), np.random.default_rng(3)
    )
    for i in range(200):
        for agent in (one, same):
            agent.act(s)
            agent.learn(0.1 * math.sin(i), s)
    assert np.any(one.weights != 0) and np.array_equal(one.weights, same.weights)


def test_steering_gain_bound_projects_w1_w2_and_keeps_their_sum():
    """steering_gain_max with the symmetric lower end (steering_gain_min None): after eq. (8)
    (w1, w2) is the nearest point with |w2 - w1| <= the bound; w1 + w2 and w3 are untouched, and a
    gain inside the bound is left exactly as eq. (8) made it."""
    s = np.array([0.2, 1.0, 10.0, 10.0])
    for start, bound in (((-0.01, 0.02, 0.003), 0.007), ((0.02, -0.01, -0.003), 0.007)):
        free = ActorCritic(
            LearnerConfig(initial_weights=start, actor_warmup_s=0.0, steering_gain_max=0.0),
            np.random.default_rng(4),
        )
        held = ActorCritic(
            LearnerConfig(
                initial_weights=start, actor_warmup_s=0.0, steering_gain_max=bound, steering_gain_min=None
            ),
            np.random.default_rng(4),
        )
        for agent in (free, held):
            agent.act(s)
            agent.learn(0.5, s)
        w1, w2, w3 = held.weights
        f1, f2, f3 = free.weights
        assert abs(w2 - w1) == pytest.approx(bound)
        assert math.copysign(1, w2 - w1) == math.copysign(1, f2 - f1)
        assert w1 + w2 == pytest.approx(f1 + f2) and w3 == f3
    inside = (-0.001, 0.002, 0.0)
    free = ActorCritic(LearnerConfig(initial_weights=inside, steering_gain_max=0.0), np.random.default_rng(5))
    held = ActorCritic(
        LearnerConfig(initial_weights=inside, steering_gain_max=0.007), np.random.default_rng(5)
    )
    for _ in range(20):
        for agent in (free, held):
            agent.act(s)
            agent.learn(0.3, s)
    assert np.array_equal(free.weights, held.weights)
    with pytest.raises(ValueError, match="steering_gain_max"):
        LearnerConfig(steering_gain_max=-0.001)


def test_the_steering_gains_sign_prior_stops_a_wrong_sign_gain_at_zero():
    """steering_gain_min 0 (the default): a step of eq. (8) that would give w2 - w1 the wrong sign
    ends at gain 0, with w1 + w2 and w3 as eq. (8) made them; a right-sign gain is still capped at
    steering_gain_max; None is the symmetric bound, bit for bit the same as minus the bound; and a
    lower end above the upper one is rejected."""
    s = np.array([0.2, 1.0, 10.0, 10.0])

    def one_step(start, **bound):
        agent = ActorCritic(
            LearnerConfig(initial_weights=start, actor_warmup_s=0.0, **bound), np.random.default_rng(4)
        )
        agent.act(s)
        agent.learn(0.5, s)
        return agent.weights

    wrong = (0.002, -0.001, 0.003)
    f1, f2, f3 = one_step(wrong, steering_gain_max=0.0)
    assert f2 - f1 < 0  # unbounded, the step keeps the wrong sign
    w1, w2, w3 = one_step(wrong)
    assert LearnerConfig().steering_gain_min == 0.0
    assert w2 - w1 == pytest.approx(0.0, abs=1e-15)
    assert w1 + w2 == pytest.approx(f1 + f2) and w3 == f3
    w1, w2, _ = one_step((-0.01, 0.02, 0.0))
    assert w2 - w1 == pytest.approx(LearnerConfig().steering_gain_max)
    for start in (wrong, (-0.01, 0.02, 0.0), (0.02, -0.01, 0.0)):
        symmetric = one_step(start, steering_gain_min=None)
        assert np.array_equal(
            symmetric, one_step(start, steering_gain_min=-LearnerConfig().steering_gain_max)
        )
    with pytest.raises(ValueError, match="steering_gain_min"):
        LearnerConfig(steering_gain_max=0.006, steering_gain_min=0.007)


@pytest.mark.slow  # 2-4 s: the fast suite keeps its 3 minutes
def test_a_critic_with_the_speed_basis_tells_fast_from_slow_states():
    """Two states alike in s1..s4 but for s5, each repeating with its own reward: the critic with
    the speed basis learns they differ in value (the ordering of the rewards); the paper's critic,
    blind to s5, cannot tell them apart."""
    slow, fast = np.array([0.1, 1.0, 10.0, 10.0, 0.2]), np.array([0.1, 1.0, 10.0, 10.0, 1.4])

    def values(speed_centres):
        cfg = LearnerConfig(actor_lr=0.0, actor_bias_lr=0.0, critic=CriticConfig(speed_centres=speed_centres))
        agent = ActorCritic(cfg, np.random.default_rng(0))
        out = {}
        for _ in range(150):  # 6000 learning steps
            for s, r in ((slow, -0.1), (fast, 0.3)):
                for _ in range(20):
                    agent.act(s)
                    agent.learn(r, s)
                agent.act(s)
                out[r] = agent.value
        return out

    on, off = values(7), values(0)
    # Each state is learned only with itself as the successor, so the fixed points are r / (1 - gamma):
    # -20 and 60 at gamma 0.995, 80 apart. After 6000 learning steps the speed basis has them 28 apart
    # (measured; 46 after 12,000, 77 after 48,000), the paper's critic 0.67: one value for both,
    # drifting between them.
    assert on[0.3] - on[-0.1] > 15.0
    assert abs(off[0.3] - off[-0.1]) < 2.0


# --- w3 by paired perturbation (learner.drive_rule = "paired") -------------------------------------
def _paired_climb(peak: float, steps: int, w3: float = 0.0, noise: float = 0.2, drift: float = 0.0):
    """PairedDrive on a made-up landscape r(w3) = -(w3 - peak)^2 (reward per step), plus white noise
    and a steady drift in time; returns w3 after ``steps`` control steps and the slopes it saw."""
    from snakecpg.learning.learner.paired_drive import PairedDrive

    cfg = LearnerConfig(drive_rule="paired")
    pd = PairedDrive(cfg, dt_s=0.1)
    rng = np.random.default_rng(0)
    for k in range(steps):
        effective = w3 + pd.dither
        reward = -10.0 * (effective - peak) ** 2 + noise * rng.standard_normal() + drift * k
        w3 = pd.learn(w3, reward)
    return w3, pd


def test_paired_drive_climbs_to_an_inside_optimum_and_to_the_bands_edge():
    # 6000 steps = 600 s = 20 pairs of 2 x 15 s.
    w3, pd = _paired_climb(peak=0.06, steps=6000)
    assert pd.pairs == 20 and w3 == pytest.approx(0.06, abs=0.02)
    w3, _ = _paired_climb(peak=-0.08, steps=6000, w3=0.1)
    assert w3 == pytest.approx(-0.08, abs=0.02)
    cfg = LearnerConfig()
    w3, _ = _paired_climb(peak=0.6, steps=6000)  # beyond the band: w3 ends at its top, not past it
    assert w3 == pytest.approx(cfg.drive_max - cfg.drive_offset, abs=1e-12)


def test_paired_drive_is_not_fooled_by_a_reward_that_drifts():
    # The reward rises steadily by 1 per 1000 s (far more than the slope over +-0.02 of w3 earns in
    # one pair); on a flat landscape the alternating order cancels it.
    w3, _ = _paired_climb(peak=0.0, steps=12000, noise=0.0, drift=1e-4)
    assert abs(w3) < 0.01  # in one order only, each pair would read -0.375 and w3 end near -0.09


def test_the_paired_rule_dithers_only_while_learning_and_keeps_the_papers_rule_otherwise():
    features = np.array([0.1, 0.5, 10.0, 10.0, 0.0])
    frozen = ActorCritic(LearnerConfig(drive_rule="paired", learning=False), np.random.default_rng(0))
    paper = ActorCritic(LearnerConfig(learning=False), np.random.default_rng(0))
    for _ in range(400):
        a, b = frozen.act(features), paper.act(features)
        assert a == b  # no dither when frozen: the same drives, draw for draw
        frozen.learn(0.5, features)
        paper.learn(0.5, features)
    learning = ActorCritic(LearnerConfig(drive_rule="paired"), np.random.default_rng(0))
    means = []
    for _ in range(400):
        learning.act(features)
        means.append(learning.mean_drive(0.0)[0])
        learning.learn(0.5, features, actor_active=True)
    # Held 0.02 above for 15 s (150 steps), then below: the mean drive steps by 2 x dither.
    assert max(means) - min(means) == pytest.approx(0.04, abs=1e-3)


@pytest.mark.slow  # 18 s of training: the fast suite's longest test, kept out of its 3 minutes
def test_on_the_real_plant_the_paired_rule_climbs_where_the_floor_pays():
    """Friction 1, aligned start, 200 s: the reward rises with w3 to the band's top there
    (``snakecpg landscape``: +0.69 at w3 = 0, +0.92 at +0.15), and the paired rule takes w3 a third
    of the way up or more in 200 s; eq. (8) for w3 (the paper's rule) leaves it within +-0.03 of 0."""
    from snakecpg.learning.config.run import RunConfig
    from snakecpg.learning.run.trainer import train

    def final_w3(rule: str) -> float:
        cfg = RunConfig(duration_s=200.0, seed=0, friction_schedule=((0.0, 1.0),))
        cfg = dataclasses.replace(cfg, learner=dataclasses.replace(cfg.learner, drive_rule=rule))
        trainer, summary = train(cfg, runs_dir=None, plots=False)
        assert summary["state"] == "finished"
        return float(trainer.agent.weights[2])

    assert final_w3("paired") > 0.05
    assert abs(final_w3("paper")) < 0.03
