"""The CPG-actor-critic learner: critic with TD(lambda) (eqs. 2-5), Gaussian actor (eqs. 10-12)
with policy-gradient eligibility traces (eqs. 6-8).

The agent never resets: the paper's task is one continuing run in a changing environment. The
critic's basis, :class:`~snakecpg.learning.learner.critic.CriticConfig` and
:class:`~snakecpg.learning.learner.critic.GaussianGridBasis`, is :mod:`snakecpg.learning.learner.critic`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from snakecpg.learning.learner.critic import CriticConfig, GaussianGridBasis
from snakecpg.learning.learner.paired_drive import PairedDrive

DRIVE_FLOOR = 0.2
"""The CPG's working range from below: under this drive it falls silent (the default of
``LearnerConfig.drive_clip_min`` and the Gymnasium environment's lowest action)."""
DRIVE_CEILING = 0.9
"""The CPG's working range from above: towards 1.0 its output turns tonic (the default of
``drive_clip_max`` and the environment's highest action)."""


@dataclass(frozen=True)
class LearnerConfig:
    """Hyper-parameters of the actor-critic. Time-step quantities are per control interval."""

    gamma: float = 0.995
    """gamma, eq. (2): discount per control interval, 0.995 being a 20 s horizon
    (docs/design-choices.md#discount-gamma)."""
    lam: float = 0.7
    """lambda, eqs. (4), (7): decay of the eligibility traces per control interval
    (docs/design-choices.md#exploration-noise-and-trace-decay)."""
    actor_bias_lam: float | None = 0.995
    """lambda of w3's eligibility trace alone, eq. (7), 0.995 being about 10 s with gamma 0.995
    (None: ``lam``, the paper's one trace); w3 follows it under ``drive_rule`` "paper" only
    (docs/design-choices.md#trace-of-w3)."""
    steering_gain_max: float = 0.006
    """Upper end of the bound on the steering gain w2 - w1 (per deg of the policy's s1): after each
    eq. (8) step (w1, w2) is projected onto ``steering_gain_min`` <= w2 - w1 <= this, keeping
    w1 + w2 (0: no bound at either end, the paper's rule) (docs/design-choices.md#steering-gain-bound)."""
    steering_gain_min: float | None = 0.0
    """Lower end of that bound on w2 - w1 (per deg; None: minus ``steering_gain_max``, the symmetric
    bound), used only with a bound (``steering_gain_max`` > 0); 0 is a sign prior
    (docs/design-choices.md#steering-gain-sign-prior)."""
    critic_lr: float = 0.05
    """alpha_v, eq. (5): the critic's learning rate."""
    actor_lr: float = 2e-7
    """alpha_pi, eq. (8), for the steering gains w1, w2 (s1 in the policy's units, see ``s1_scale``)."""
    actor_bias_lr: float = 2e-6
    """alpha_pi, eq. (8), for w3, the common drive offset, under ``drive_rule`` "paper"; the paper
    uses one rate for all three weights (``actor_lr``'s value here) (docs/design-choices.md#rate-of-w3)."""
    sigma: float = 0.025
    """sigma, eq. (10): standard deviation of the exploration noise on each drive, fixed
    (docs/design-choices.md#exploration-noise-and-trace-decay)."""
    s1_scale: float = 180.0 / math.pi
    """Factor from s1 in rad to the policy's units in eqs. (11)-(12): 180/pi, degrees
    (docs/design-choices.md#s1-in-the-policy)."""
    s1_clip: float = 15.0
    """Saturation of s1 in the policy, in the policy's units (deg; 180 or more: none, eqs. (11)-(12)
    as written, since |s1| <= 180 deg) (docs/design-choices.md#s1-in-the-policy)."""
    s1_average_steps: int = 5
    """The policy's s1 is the circular mean of the last this many control steps' s1 (1: the
    instantaneous s1 of eqs. (11)-(12)); the critic always sees the instantaneous s1
    (docs/design-choices.md#averaged-s1-in-the-policy)."""
    drive_offset: float = 0.5
    """The constant 0.5 of eqs. (11)-(12)."""
    drive_min: float = 0.35
    """Lower end of the band the policy's mean drives are projected into, keeping their difference
    (``bound_drive``) (docs/design-choices.md#drive-band)."""
    drive_max: float = 0.65
    """Upper end of that band (0.9 on the faithful plant, ``configs/faithful-plant.toml``: the CPG's
    working edge, where the noisy drive is clipped) (docs/design-choices.md#drive-band)."""
    drive_band: bool = True
    """Project the policy's mean drives into [``drive_min``, ``drive_max``] (``bound_drive``) before
    the noise is added (False: eqs. (11)-(12)'s means as they are, the paper's policy; the "paired"
    rule still keeps w3 in the band) (docs/design-choices.md#drive-band)."""
    drive_difference_straight_through: bool = True
    """While the band clips the drive difference, pass its gradient straight through in eq. (6)
    (False: the exact gradient of ln pi, zero for the clipped part)
    (docs/design-choices.md#drive-band)."""
    drive_clip: bool = True
    """Clip the noisy drive u of eq. (10) to [``drive_clip_min``, ``drive_clip_max``] before it
    reaches the CPG (False: eq. (10)'s draw as it is, the paper's)
    (docs/design-choices.md#noisy-drive-clip)."""
    drive_clip_min: float = DRIVE_FLOOR
    """The noisy drive's clip from below: the CPG falls silent under it."""
    drive_clip_max: float = DRIVE_CEILING
    """The noisy drive's clip from above: towards 1.0 the CPG's output turns tonic."""
    actor_warmup_s: float = 20.0
    """Critic-only time at the start of a run before the actor's weights move (s)."""
    actor_delta_baseline_steps: float = 20.0
    """Time constant (control intervals) of a running mean of delta, taken before this step's delta,
    that the actor subtracts from delta in eq. (8); 0 turns it off, the paper's rule
    (docs/design-choices.md#delta-baseline)."""
    actor_bias_delta_baseline_steps: float | None = None
    """Time constant (control intervals) of a running mean of delta for w3 alone, like
    ``actor_delta_baseline_steps`` but with gain 1 / min(steps seen, this), so it starts as the
    plain mean (None: w3 shares that one; 0: none for w3) (docs/design-choices.md#delta-baseline-of-w3)."""
    common_drive_projection: bool = False
    """How w3 meets the drive band: False gives the common part its exact, zero gradient while the
    common drive is shifted into the band; True gives w3 the common noise's gradient then too and
    projects w3 onto the band, less ``drive_offset``, after each eq. (8) step
    (docs/design-choices.md#common-drive-projection)."""
    drive_rule: str = "paired"
    """How w3, the common drive, learns: "paired" holds w3 a little above, then below, its value
    and moves it along the slope of the mean rewards, the steering gains keeping eq. (8); "paper" is
    eq. (8) for w3 too, with w3's eligibility trace (the learner before the choice, its runs
    byte-identical) (docs/design-choices.md#paired-perturbation-of-w3)."""
    drive_dither: float = 0.02
    """"paired": the half-amplitude (drive units) w3 is held above, then below, its value."""
    drive_block_s: float = 15.0
    """"paired": how long (s) each half of a pair holds w3 + or - ``drive_dither``."""
    drive_settle_s: float = 6.0
    """"paired": the start of each half (s) left out of its mean reward, while the crawl answers."""
    drive_rate: float = 0.006
    """"paired": w3 moves by this times the slope estimate (reward per step per unit of w3) after
    each pair, then is kept in the band less ``drive_offset``."""
    torque_cost: float = 0.25
    """Weight c of sum tau^2 in reward eq. (9) (N^-2 m^-2 per m/s); 0.25 is the paper's weight 1
    with torques in units of 2 N m (docs/design-choices.md#energy-weight)."""
    reward_off_target_speed: bool = True
    """Eq. (9) with |y-dot_1| replaced by |(min(x-dot_1, 0), y-dot_1)|, so that the head's whole
    speed counts while it moves away from the target, r = v (cos e - 1) there (False: eq. (9) as
    written) (docs/design-choices.md#off-target-speed-in-the-reward)."""
    learning: bool = True
    """False freezes every weight (the no-learning comparison run); the noise is still applied."""
    initial_weights: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Actor weights (w1, w2, w3) at t = 0 (paper: all 0); set them, with ``learning`` false, to
    evaluate a learned policy frozen, as ``snakecpg reproduce`` does for the adaptation check."""
    critic: CriticConfig = field(default_factory=CriticConfig)
    """The critic's basis."""

    def __post_init__(self) -> None:
        checks = {
            "gamma": 0 <= self.gamma < 1,
            "lam": 0 <= self.lam <= 1,
            "actor_bias_lam": self.actor_bias_lam is None or 0 <= self.actor_bias_lam <= 1,
            "steering_gain_max": self.steering_gain_max >= 0,
            "steering_gain_min": self.steering_gain_min is None
            or self.steering_gain_max == 0
            or self.steering_gain_min <= self.steering_gain_max,
            "critic_lr": self.critic_lr >= 0,
            "actor_lr": self.actor_lr >= 0,
            "actor_bias_lr": self.actor_bias_lr >= 0,
            "sigma": self.sigma > 0,
            "s1_scale": self.s1_scale > 0,
            "s1_clip": self.s1_clip > 0,
            "drive_min": self.drive_min >= 0,
            "drive_max": self.drive_max > self.drive_min,
            "drive_clip_min": self.drive_clip_min >= 0,
            "drive_clip_max": self.drive_clip_max > self.drive_clip_min,
            "actor_warmup_s": self.actor_warmup_s >= 0,
            "actor_delta_baseline_steps": self.actor_delta_baseline_steps == 0
            or self.actor_delta_baseline_steps >= 1,
            "actor_bias_delta_baseline_steps": self.actor_bias_delta_baseline_steps in (None, 0)
            or self.actor_bias_delta_baseline_steps >= 1,
            "torque_cost": self.torque_cost >= 0,
            "drive_dither": self.drive_dither > 0,
            "drive_block_s": self.drive_block_s > 0,
            "drive_settle_s": 0 <= self.drive_settle_s < self.drive_block_s,
            "drive_rate": self.drive_rate >= 0,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (ok and (value is None or math.isfinite(value))):
                raise ValueError(f"{name}: out of range: {value!r}")
        for name in ("drive_band", "drive_difference_straight_through", "drive_clip"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: must be true or false, got {getattr(self, name)!r}")
        if self.drive_rule not in DRIVE_RULES:
            raise ValueError(f"drive_rule: must be one of {', '.join(DRIVE_RULES)}, got {self.drive_rule!r}")
        if not (isinstance(self.s1_average_steps, int) and self.s1_average_steps >= 1):
            raise ValueError(f"s1_average_steps: must be an integer >= 1, got {self.s1_average_steps!r}")
        if len(self.initial_weights) != 3 or not all(math.isfinite(w) for w in self.initial_weights):
            raise ValueError(f"initial_weights: must be three finite numbers, got {self.initial_weights!r}")

    @property
    def w3_band(self) -> tuple[float, float]:
        """The band of w3: the drive band [drive_min, drive_max] less ``drive_offset`` (eqs. 11-12)."""
        return self.drive_min - self.drive_offset, self.drive_max - self.drive_offset


DRIVE_RULES = ("paper", "paired")
"""The values of ``LearnerConfig.drive_rule``."""


def bound_drive(mean_l: float, mean_r: float, lo: float, hi: float) -> tuple[float, float, bool]:
    """Project the policy's mean drives into the band [lo, hi], keeping their difference.

    The difference d = (l - r) / 2 is clipped to +-(hi - lo) / 2 first, then the common part
    m = (l + r) / 2 is shifted as little as needed for both drives to lie in the band. Unlike clipping
    each drive, this never cancels a steering command: a saturated policy still turns the snake.
    Returns the bounded (l, r) and whether the common part had to be shifted.
    """
    m = 0.5 * (mean_l + mean_r)
    half = 0.5 * (hi - lo)
    d = min(max(0.5 * (mean_l - mean_r), -half), half)
    m_bounded = min(max(m, lo + abs(d)), hi - abs(d))
    return m_bounded + d, m_bounded - d, m_bounded != m


class ActorCritic:
    """Critic V(s) = w_v . phi(s) and Gaussian actor with mean eqs. (11)-(12)."""

    def __init__(self, cfg: LearnerConfig, rng: np.random.Generator, dt_s: float = 0.1) -> None:
        """``dt_s``: the control interval (s), which the "paired" drive rule times its blocks by."""
        self.cfg = cfg
        self.rng = rng
        self.basis = GaussianGridBasis(cfg.critic)
        self.critic_weights = np.zeros(self.basis.size)
        self.critic_trace = np.zeros(self.basis.size)
        self.weights = np.array(cfg.initial_weights, dtype=float)
        """Actor weights (w1, w2, w3), starting at ``initial_weights`` (paper: 0)."""
        self.actor_trace = np.zeros(3)
        self._actor_lr = np.array([cfg.actor_lr, cfg.actor_lr, cfg.actor_bias_lr])
        self._clip_lo = cfg.drive_clip_min if cfg.drive_clip else -math.inf
        self._clip_hi = cfg.drive_clip_max if cfg.drive_clip else math.inf
        # Eq. (7)'s decay per weight (w1, w2, w3); w3's lambda is the shared one unless set.
        bias_lam = cfg.lam if cfg.actor_bias_lam is None else cfg.actor_bias_lam
        self._actor_decay = cfg.gamma * np.array([cfg.lam, cfg.lam, bias_lam])
        self._phi = np.zeros(self.basis.size)
        self._value = 0.0
        self._policy_s1 = 0.0
        self._next_features: np.ndarray | None = None
        self._next_phi = self._phi
        self._common_bounded = False
        self._difference_clipped = False
        self._noise = np.zeros(2)
        self._delta_mean = 0.0
        self._bias_delta_mean = 0.0
        self._bias_delta_seen = 0
        self._s1_sin = np.zeros(cfg.s1_average_steps)
        self._s1_cos = np.zeros(cfg.s1_average_steps)
        self._s1_seen = 0
        self._paired = cfg.drive_rule == "paired"
        if self._paired:
            self._pair = PairedDrive(cfg, dt_s)

    # Policy -----------------------------------------------------------------
    def policy_input(self, s1_rad: float) -> float:
        """s1 as it enters eqs. (11)-(12): in the policy's units, saturated at +-s1_clip."""
        c = self.cfg.s1_clip
        return min(max(s1_rad * self.cfg.s1_scale, -c), c)

    def policy_s1(self, s1_rad: float) -> float:
        """Record this step's s1 and return the s1 the policy acts on (rad): the circular mean of
        the last ``s1_average_steps`` values (fewer at the start of a run)."""
        n = self.cfg.s1_average_steps
        if n == 1:
            return s1_rad
        i = self._s1_seen % n
        self._s1_sin[i] = math.sin(s1_rad)
        self._s1_cos[i] = math.cos(s1_rad)
        self._s1_seen += 1
        return math.atan2(self._s1_sin.sum(), self._s1_cos.sum())

    def mean_drive(self, s1_rad: float) -> tuple[float, float]:
        """Eqs. (11)-(12): (u-bar_LN, u-bar_RN) for heading error s1 (rad)."""
        w1, w2, w3 = self.weights
        x = self.policy_input(s1_rad)
        if self._paired:
            w3 += self._pair.dither
        base = w3 + self.cfg.drive_offset
        return w1 * x + base, w2 * x + base

    def act(self, features: np.ndarray) -> tuple[float, float]:
        """Observe s(t), draw u(t) from eq. (10) around the bounded mean, return the drives to apply.

        Must be followed by :meth:`learn` with this step's outcome.
        """
        cfg = self.cfg
        # s(t) is usually the s(t+1) that learn() just evaluated: reuse its activations.
        self._phi = self._next_phi if features is self._next_features else self.basis(features)
        self._value = float(self.critic_weights @ self._phi)
        s1 = self.policy_s1(features[0])
        self._policy_s1 = self.policy_input(s1)
        b_l, b_r = self.mean_drive(s1)
        if cfg.drive_band:
            self._difference_clipped = abs(b_l - b_r) > cfg.drive_max - cfg.drive_min
            b_l, b_r, self._common_bounded = bound_drive(b_l, b_r, cfg.drive_min, cfg.drive_max)
        self._noise = self.rng.standard_normal(2) * cfg.sigma
        u_l = min(max(b_l + self._noise[0], self._clip_lo), self._clip_hi)
        u_r = min(max(b_r + self._noise[1], self._clip_lo), self._clip_hi)
        return u_l, u_r

    @property
    def value(self) -> float:
        """V(s(t)) of the last observed state."""
        return self._value

    # Learning ---------------------------------------------------------------
    def _bound_steering_gain(self) -> None:
        """Project (w1, w2) onto ``steering_gain_min`` <= w2 - w1 <= ``steering_gain_max``, the nearest
        such point: both move by the same amount, so w1 + w2 is kept."""
        gain = self.weights[1] - self.weights[0]
        g_max = self.cfg.steering_gain_max
        g_min = -g_max if self.cfg.steering_gain_min is None else self.cfg.steering_gain_min
        bounded = min(max(gain, g_min), g_max)
        if bounded != gain:
            shift = 0.5 * (gain - bounded)
            self.weights[0] += shift
            self.weights[1] -= shift

    def learn(self, reward: float, next_features: np.ndarray, actor_active: bool = True) -> float:
        """Apply eqs. (2)-(8) for the transition s(t) -> s(t+1) with reward r(t); return delta(t).

        The noise u - mean is drawn around the *bounded* mean and always reaches the CPG. Inside the
        band the eligibility eq. (6) is the exact gradient of ln pi. When the bound is active:
        the drive *difference* is passed straight through (its exact gradient is zero when
        saturated, which would leave a wrong-sign policy stuck: docs/design-choices.md#drive-band),
        while the *common* part gets its exact, zero gradient (else w3 would run off without bound
        while the drive sits at the band's edge). With ``common_drive_projection`` w3 gets the
        common noise's gradient even then and is projected onto the band instead.
        """
        cfg = self.cfg
        self._next_features = next_features
        self._next_phi = self.basis(next_features)
        next_value = float(self.critic_weights @ self._next_phi)
        delta = reward + cfg.gamma * next_value - self._value  # eq. (2)
        decay = cfg.gamma * cfg.lam
        self.critic_trace *= decay  # eq. (4)
        self.critic_trace += self._phi  # eq. (3): dV/dw_v = phi(s)
        # Eq. (6) for the Gaussian eq. (10) with means eqs. (11)-(12): d ln pi / d u-bar is
        # (u - u-bar) / sigma^2, times d u-bar / dw = (s1, 0, 1) for the left drive, (0, s1, 1) for the
        # right. The bound on the mean is passed straight through (see learn()).
        g_l, g_r = self._noise / (cfg.sigma * cfg.sigma)
        g_noise = g_l + g_r
        g_common = 0.0 if self._common_bounded else g_noise
        g_diff = g_l - g_r
        if self._difference_clipped and not cfg.drive_difference_straight_through:
            g_diff = 0.0  # the exact gradient: the clipped difference does not depend on w1, w2
        g_l, g_r = 0.5 * (g_common + g_diff), 0.5 * (g_common - g_diff)
        x = self._policy_s1
        # w3's: the exact one (g_l + g_r as recombined, bit for bit the rule before the projection),
        # or with the projection the common noise's, shifted or not.
        g_w3 = g_noise if cfg.common_drive_projection else g_l + g_r
        grad = np.array([g_l * x, g_r * x, g_w3])
        self.actor_trace *= self._actor_decay  # eq. (7)
        self.actor_trace += grad
        actor_delta = delta
        if cfg.actor_delta_baseline_steps:
            actor_delta = delta - self._delta_mean
            self._delta_mean += (delta - self._delta_mean) / cfg.actor_delta_baseline_steps
        bias_steps = cfg.actor_bias_delta_baseline_steps
        if bias_steps is not None:
            # w3's own baseline (see the field): the steering gains keep the shared delta.
            bias_delta = delta - self._bias_delta_mean if bias_steps else delta
            if bias_steps:
                self._bias_delta_seen += 1
                gain = 1.0 / min(self._bias_delta_seen, bias_steps)
                self._bias_delta_mean += (delta - self._bias_delta_mean) * gain
            actor_delta = np.array([actor_delta, actor_delta, bias_delta])
        if cfg.learning:
            self.critic_weights += cfg.critic_lr * delta * self.critic_trace  # eq. (5)
            if actor_active:
                w3 = self.weights[2]
                self.weights += self._actor_lr * actor_delta * self.actor_trace  # eq. (8)
                if self._paired:
                    self.weights[2] = self._pair.learn(w3, reward)
                if cfg.steering_gain_max:
                    self._bound_steering_gain()
                if cfg.common_drive_projection:
                    lo, hi = cfg.w3_band
                    self.weights[2] = min(max(self.weights[2], lo), hi)
        return delta
