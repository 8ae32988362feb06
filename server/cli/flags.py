"""The command line's values: one flag per config field, generated from the config dataclasses, and
the parsers of every value a flag takes.

Each config field ``learner.sigma`` becomes ``--learner.sigma X`` (grouped by table, the field's
docstring as its help; ``--config FILE.toml`` first, then the flags on top). A flag takes what its
help says: numbers (negative ones and ``1e-5`` too, with or without ``=``), ``none`` for an optional
number, a list of numbers as ``a,b,c``, ``"[a, b, c]"`` or ``"a b c"``, a schedule as ``"T:V,T:V"``.
Only the flags given reach the config, which :func:`build_config` checks whole with the one
validator: a bad value gets a :class:`~snakecpg.learning.config.run.ConfigError` naming the field,
in the words a TOML file or an API body gets, before anything runs.
"""

from __future__ import annotations

import argparse
import math
import re
import typing

from snakecpg.learning.config.presets import PRESETS, preset_overrides
from snakecpg.learning.config.run import ConfigError, RunConfig
from snakecpg.learning.config.schema import ConfigField, config_fields, is_schedule
from snakecpg.learning.config.validate import from_dict, load_toml, merge, nest

DEFAULT_RUNS_DIR = "runs"
CONFIG_DEST = "config:"
"""Prefix of the argparse destinations that hold config fields (``config:learner.sigma``)."""
FLAG_ALIASES = {"duration_s": ("--duration",)}
"""Older flag names kept next to the generated ones (users' scripts call them)."""

__all__ = ["CONFIG_DEST", "ConfigError", "DEFAULT_RUNS_DIR", "FLAG_ALIASES"]


def config_overrides(args: argparse.Namespace) -> dict:
    """The overrides of ``--preset NAME`` (if any), then ``--config FILE.toml``'s on top, then the
    command line's field flags, as a nested dict (not validated yet)."""
    name = getattr(args, "preset", None)
    data = preset_overrides(name) if name else {}
    if getattr(args, "config", None):
        data = merge(data, load_toml(args.config))
    flags = {k[len(CONFIG_DEST) :]: v for k, v in vars(args).items() if k.startswith(CONFIG_DEST)}
    return merge(data, nest(flags))


def build_config(args: argparse.Namespace) -> RunConfig:
    """The config of :func:`config_overrides`. Raises :class:`ConfigError` naming the bad field,
    before any simulation starts."""
    return from_dict(RunConfig, config_overrides(args))


# ---------------------------------------------------------------------- values
def finite_float(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return value


_LIST_SEPARATORS = re.compile(r"[,\s]+")


def float_list(text: str) -> tuple[float, ...]:
    """Numbers separated by commas and/or spaces, optionally in brackets: ``1,2``, ``"[1, 2]"``,
    ``"1 2"``."""
    body = text.strip()
    if body[:1] in "[(" and body[-1:] in "])":
        body = body[1:-1]
    try:
        return tuple(finite_float(part) for part in _LIST_SEPARATORS.split(body.strip()) if part)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"a comma-separated list of numbers: {exc}") from None


def drive_step(text: str) -> float:
    """A common-drive step in [-0.3, 0.3], not 0."""
    value = finite_float(text)
    if not -0.3 <= value <= 0.3 or value == 0:
        raise argparse.ArgumentTypeError(f"a drive step in [-0.3, 0.3], not 0: got {value:g}")
    return value


def _number_tuple(annotation: typing.Any) -> int | None:
    """N for ``tuple[float, ...N times]`` (a fixed-length tuple of numbers), else None."""
    args = typing.get_args(annotation)
    if typing.get_origin(annotation) is tuple and args and all(a in (float, int) for a in args):
        return len(args)
    return None


def _as_number(text: str) -> int | float | str:
    """``text`` as the number it spells (an int where it is one), else the text itself: what the
    value is allowed to be is the config validator's to say, in the words it says it for a TOML file
    or an API body ("learner.sigma: input should be a valid number, got 'abc'")."""
    body = text.strip()
    for kind in (int, float):
        try:
            return kind(body)
        except ValueError:
            pass
    return text


def _as_optional_number(text: str) -> int | float | str | None:
    """``none`` as None, else :func:`_as_number`."""
    return None if text.strip().lower() == "none" else _as_number(text)


def _as_numbers(text: str) -> list[int | float | str]:
    """Numbers separated by commas and/or spaces, optionally in brackets (``1,2``, ``"[1, 2]"``,
    ``"1 2"``), each as :func:`_as_number` reads it."""
    body = text.strip()
    if body[:1] in "[(" and body[-1:] in "])":
        body = body[1:-1]
    return [_as_number(part) for part in _LIST_SEPARATORS.split(body.strip()) if part]


def _flag_kind(f: ConfigField) -> tuple[dict, str]:
    """argparse keywords and a metavar for the field's type. A value is read as the number or text
    it spells and never refused here: :func:`build_config` checks it with the rest of the config."""
    ann = f.annotation
    if ann is bool:
        return {"action": argparse.BooleanOptionalAction}, ""
    if ann is int:
        return {"type": _as_number}, "N"
    if ann is float:
        return {"type": _as_number}, "X"
    if ann == float | None:
        return {"type": _as_optional_number}, "X|none"
    if is_schedule(ann):
        return {"type": str}, '"T:V,T:V"'  # parsed (and checked) by from_dict
    n = _number_tuple(ann)
    if n is not None:
        return {"type": _as_numbers}, ",".join(("LO", "HI") if n == 2 else ("X",) * n)
    return {"type": str}, "TEXT"


def _default_text(value) -> str:
    if isinstance(value, tuple) and value and isinstance(value[0], tuple):
        return ",".join(f"{t:g}:{v:g}" for t, v in value) or "none"
    if isinstance(value, tuple):
        return ",".join(f"{v:g}" for v in value)
    return str(value)


def add_config_flags(p: argparse.ArgumentParser) -> None:
    """``--config FILE.toml`` and one flag per config field (``--learner.sigma 0.06``), grouped by
    table, with the field's docstring as its help. Only flags given reach the config."""
    p.usage = "%(prog)s [options] [--preset NAME] [--config FILE.toml] [--FIELD VALUE ...]"
    p.add_argument(
        "--preset",
        choices=list(PRESETS),
        help="a named config (configs/<name>.toml, shipped in the package too): the plants "
        "(ideal-plant, faithful-plant) and learners (paper-exact: the paper's learner as written; "
        "paper-learner: w3 by eq. (8)); --config and the field flags go on top",
    )
    p.add_argument("--config", metavar="FILE.toml", help="TOML file with config overrides")
    groups: dict[str, argparse._ArgumentGroup] = {}
    for f in config_fields():
        group = groups.get(f.table)
        if group is None:
            title = f"config: {f.table}" if f.table else "config: the run"
            group = groups[f.table] = p.add_argument_group(title)
        kind, metavar = _flag_kind(f)
        flags = ["--" + f.path.replace("_", "-"), *FLAG_ALIASES.get(f.path, ())]
        if metavar:
            kind["metavar"] = metavar
        group.add_argument(
            *flags,
            dest=CONFIG_DEST + f.path,
            default=argparse.SUPPRESS,
            help=f"{f.doc} (default {_default_text(f.default)})".replace("%", "%%"),
            **kind,
        )


_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d)")


def join_negative_values(argv: list[str]) -> list[str]:
    """``--flag -1e-5`` as ``--flag=-1e-5``: argparse takes a token that starts with ``-`` for an
    option unless it is a plain negative number (``-0.5``), so ``-1e-5`` or ``-0.4,0.1`` would be
    refused. No option of this command starts with a digit, so such a token is always a value."""
    out: list[str] = []
    for token in argv:
        if out and _NEGATIVE_VALUE.match(token) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out
