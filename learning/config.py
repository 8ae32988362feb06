"""Experiment configuration: frozen dataclasses, loaded and validated from TOML or dicts.

Validation (types, finiteness, ranges, unknown keys) happens before any simulation starts; errors name
the offending field, e.g. ``learner.sigma: must be positive``.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from learning.agent import CriticConfig, LearnerConfig
from sim.coupled import CoupledConfig, MuscleConfig
from sim.cpg import CPGConfig
from sim.model import SnakeModelConfig

MAX_FRICTION = 10.0
"""Largest accepted friction coefficient (a rubber wheel on concrete is about 1)."""


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type, out of range, or unknown."""


@dataclass(frozen=True)
class ExperimentConfig:
    """One continuing training run (paper Sec. 4)."""

    duration_s: float = 3000.0
    """Simulated time of the run."""
    seed: int = 0
    """Seed of the run's single random generator (exploration noise)."""
    friction_schedule: tuple[tuple[float, float], ...] = ((0.0, 1.0), (1000.0, 0.1))
    """(time s, friction) pairs, applied at the first control step at or after each time; the paper's
    1.0 for 0-1000 s, then 0.1."""
    target_heading_deg: float = 0.0
    """Target direction, degrees counter-clockwise from +x (paper: +x)."""
    initial_heading_deg: float | None = None
    """Heading of the straight body at t = 0; None means along the target (paper)."""
    target_schedule: tuple[tuple[float, float], ...] = ()
    """Optional (time s, target heading deg) changes during the run (re-targeting experiments)."""
    log_every: int = 1
    """Write one metrics.csv row every this many control steps."""
    system: CoupledConfig = field(default_factory=CoupledConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)

    def __post_init__(self) -> None:
        if not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise ConfigError(f"duration_s: must be a positive finite number, got {self.duration_s!r}")
        if self.seed < 0:
            raise ConfigError(f"seed: must be >= 0, got {self.seed}")
        if not self.friction_schedule:
            raise ConfigError("friction_schedule: needs at least one (time, friction) entry")
        for name, sched, check in (
            ("friction_schedule", self.friction_schedule, _check_friction),
            ("target_schedule", self.target_schedule, _check_finite_angle),
        ):
            last = -math.inf
            for i, entry in enumerate(sched):
                if len(entry) != 2:
                    raise ConfigError(f"{name}[{i}]: must be a (time_s, value) pair, got {entry!r}")
                t, v = entry
                if not (math.isfinite(t) and t >= 0):
                    raise ConfigError(f"{name}[{i}]: time must be finite and >= 0, got {t!r}")
                if t <= last:
                    raise ConfigError(f"{name}[{i}]: times must increase strictly, got {t} after {last}")
                last = t
                msg = check(v)
                if msg:
                    raise ConfigError(f"{name}[{i}]: {msg}")
        if self.friction_schedule[0][0] != 0.0:
            raise ConfigError("friction_schedule: the first entry must be at time 0")
        for name in ("target_heading_deg", "initial_heading_deg"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise ConfigError(f"{name}: must be finite, got {value!r}")
        if self.log_every < 1:
            raise ConfigError(f"log_every: must be >= 1, got {self.log_every}")

    @property
    def initial_heading(self) -> float:
        """Initial heading in degrees (defaults to the target direction)."""
        return self.target_heading_deg if self.initial_heading_deg is None else self.initial_heading_deg


def _check_friction(value: float) -> str | None:
    if not (isinstance(value, int | float) and math.isfinite(value)):
        return f"friction must be a finite number, got {value!r}"
    if not (0 < value <= MAX_FRICTION):
        return f"friction must be in (0, {MAX_FRICTION}], got {value!r}"
    return None


def _check_finite_angle(value: float) -> str | None:
    if not math.isfinite(value):
        return f"angle must be finite, got {value!r}"
    return None


def parse_schedule(text: str, what: str = "friction_schedule") -> tuple[tuple[float, float], ...]:
    """Parse ``"0:1.0,1000:0.1"`` into ((0.0, 1.0), (1000.0, 0.1))."""
    entries = []
    for i, part in enumerate(p for p in text.split(",") if p.strip()):
        pieces = part.split(":")
        if len(pieces) != 2:
            raise ConfigError(f"{what}[{i}]: expected 'time:value', got {part.strip()!r}")
        try:
            entries.append((float(pieces[0]), float(pieces[1])))
        except ValueError:
            raise ConfigError(f"{what}[{i}]: not numbers: {part.strip()!r}") from None
    if not entries:
        raise ConfigError(f"{what}: empty schedule {text!r}")
    return tuple(entries)


# ------------------------------------------------------------------ dict <-> dataclass
_NESTED: dict[type, dict[str, type]] = {
    ExperimentConfig: {"system": CoupledConfig, "learner": LearnerConfig},
    CoupledConfig: {"model": SnakeModelConfig, "cpg": CPGConfig, "muscle": MuscleConfig},
    LearnerConfig: {"critic": CriticConfig},
}


def _coerce(value: Any, annotation: Any, path: str) -> Any:
    """Check ``value`` against a field annotation (float, int, bool, tuples, optionals)."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(annotation)
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(value, inner[0], path)
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: must be true or false, got {value!r}")
        return value
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: must be an integer, got {value!r}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{path}: must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{path}: must be finite, got {value!r}")
        return float(value)
    if origin is tuple:
        args = typing.get_args(annotation)
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{path}: must be a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{path}: must have {len(args)} entries, got {len(value)}")
        return tuple(_coerce(v, a, f"{path}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    return value


def from_dict(cls: type, data: dict[str, Any], path: str = "") -> Any:
    """Build the dataclass ``cls`` from a (possibly partial) nested dict, validating every value."""
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'config'}: must be a table, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}." if path else ""
        raise ConfigError(f"unknown key(s): {', '.join(where + k for k in unknown)}")
    kwargs = {}
    for name, value in data.items():
        full = f"{path}.{name}" if path else name
        sub = _NESTED.get(cls, {}).get(name)
        kwargs[name] = from_dict(sub, value, full) if sub else _coerce(value, hints[name], full)
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except ValueError as exc:
        msg = str(exc)
        if path:
            # "sigma: out of range" from a nested dataclass becomes "learner.sigma: out of range".
            msg = f"{path}.{msg}" if re.match(r"^\w+:", msg) else f"{path}: {msg}"
        raise ConfigError(msg) from None


def to_dict(cfg: Any) -> dict[str, Any]:
    """The dataclass as plain nested dicts/lists (JSON- and TOML-friendly)."""
    return dataclasses.asdict(cfg)


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML config file into a dict (validated later by :func:`from_dict`)."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None


def merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """Deep-merge ``override`` into a copy of ``base``."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out
