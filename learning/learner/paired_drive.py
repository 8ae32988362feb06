"""w3, the common drive, by paired perturbation (``LearnerConfig.drive_rule = "paired"``), in place of
eq. (8) for w3 (docs/design-choices.md#paired-perturbation-of-w3)."""

from __future__ import annotations

from typing import Protocol


class PairedDriveConfig(Protocol):
    """The fields of :class:`snakecpg.learning.learner.actor_critic.LearnerConfig` the rule reads."""

    drive_dither: float
    drive_block_s: float
    drive_settle_s: float
    drive_rate: float

    @property
    def w3_band(self) -> tuple[float, float]: ...


class PairedDrive:
    """w3 by paired perturbation (``drive_rule = "paired"``): w3 is held ``drive_dither`` above its
    value for ``drive_block_s``, then as far below (the order alternates from pair to pair, so a
    steady drift of the reward cancels over two pairs); each half's mean reward, its first
    ``drive_settle_s`` left out, gives the slope estimate g = (R+ - R-) / (2 dither) (reward per step
    per unit of w3), and w3 moves by ``drive_rate`` g, kept in the band [drive_min, drive_max] less
    ``drive_offset``. A sustained step of the drive is what the crawl answers, seconds later; a fresh
    draw each step mostly is not (docs/design-choices.md#paired-perturbation-of-w3)."""

    def __init__(self, cfg: PairedDriveConfig, dt_s: float) -> None:
        self.cfg = cfg
        self.block_steps = max(1, round(cfg.drive_block_s / dt_s))
        self.settle_steps = round(cfg.drive_settle_s / dt_s)
        self.dither = 0.0
        """What is added to w3 in the policy's mean now (0 until the actor starts)."""
        self.pairs = 0
        """Pairs completed (each one moved w3)."""
        self._step = 0
        self._sums = [0.0, 0.0]
        self._counts = [0, 0]
        self._first = 1.0  # the sign of the dither in the pair's first half; the second's is minus it

    def learn(self, w3: float, reward: float) -> float:
        """Take this step's reward (earned with the dither in place) and return w3 after it."""
        cfg = self.cfg
        half, k = divmod(self._step, self.block_steps)
        half %= 2
        if k >= self.settle_steps:
            self._sums[half] += reward
            self._counts[half] += 1
        self._step += 1
        if self._step % self.block_steps == 0 and half == 1:
            first, second = (total / max(n, 1) for total, n in zip(self._sums, self._counts, strict=True))
            slope = self._first * (first - second) / (2.0 * cfg.drive_dither)  # (R+ - R-) / (2 dither)
            lo, hi = cfg.w3_band
            w3 = min(max(w3 + cfg.drive_rate * slope, lo), hi)
            self.pairs += 1
            self._sums, self._counts = [0.0, 0.0], [0, 0]
            self._first = -self._first
        half = (self._step // self.block_steps) % 2
        self.dither = (self._first if half == 0 else -self._first) * cfg.drive_dither
        return w3
