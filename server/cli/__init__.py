"""The ``snakecpg`` command: train, bench, reproduce, sweep, experiment (and serve, the dashboard).

The CLI lives in ``server`` because it is the outermost layer: it may import every package, and no
package imports it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from learning.config import (
    ConfigError,
    ConfigField,
    ExperimentConfig,
    config_fields,
    from_dict,
    is_schedule,
    load_toml,
    merge,
    nest,
)
from learning.gait import SCAN_COMMON, SCAN_DIFFERENCES, SCAN_FRICTIONS

DEFAULT_RUNS_DIR = "runs"
CONFIG_DEST = "config:"
"""Prefix of the argparse destinations that hold config fields (``config:learner.sigma``)."""
FLAG_ALIASES = {"duration_s": ("--duration",)}
"""Older flag names kept next to the generated ones (users' scripts call them)."""


def config_overrides(args: argparse.Namespace) -> dict:
    """The overrides of ``--config FILE.toml`` (if any) with the command line's field flags applied
    on top, as a nested dict (not validated yet)."""
    data = load_toml(args.config) if getattr(args, "config", None) else {}
    flags = {k[len(CONFIG_DEST) :]: v for k, v in vars(args).items() if k.startswith(CONFIG_DEST)}
    return merge(data, nest(flags))


def build_config(args: argparse.Namespace) -> ExperimentConfig:
    """The config of :func:`config_overrides`. Raises :class:`ConfigError` naming the bad field,
    before any simulation starts."""
    return from_dict(ExperimentConfig, config_overrides(args))


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return value


def _optional_float(text: str) -> float | None:
    return None if text.strip().lower() == "none" else _finite_float(text)


def _float_pair(text: str) -> list[float]:
    return list(_float_list(text))  # its length is checked by the config validator


def _flag_kind(f: ConfigField) -> tuple[dict, str]:
    """argparse keywords and a metavar for the field's type."""
    ann = f.annotation
    if ann is bool:
        return {"action": argparse.BooleanOptionalAction}, ""
    if ann is int:
        return {"type": int}, "N"
    if ann is float:
        return {"type": _finite_float}, "X"
    if ann == float | None:
        return {"type": _optional_float}, "X|none"
    if is_schedule(ann):
        return {"type": str}, '"T:V,T:V"'  # parsed (and checked) by from_dict
    if ann == tuple[float, float]:
        return {"type": _float_pair}, "LO,HI"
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
    p.usage = "%(prog)s [options] [--config FILE.toml] [--FIELD VALUE ...]"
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


def _fmt(value: float | None, spec: str) -> str:
    """``value`` formatted, or "n/a" for a statistic a phase too short to have (one row) lacks."""
    return "n/a" if value is None else format(value, spec)


def cmd_train(args: argparse.Namespace) -> int:
    from learning.experiment import run_experiment

    cfg = build_config(args)
    trainer, summary = run_experiment(
        cfg, runs_dir=args.runs_dir, plots=not args.no_plots, progress=not args.quiet
    )
    for p in summary["phases"]:
        print(
            f"phase {p['start_s']:.0f}-{p['end_s']:.0f} s, friction {p['friction']:g}: "
            f"|heading error| {_fmt(p['heading_error_deg_last200'], '.1f')} deg, "
            f"forward speed {_fmt(p['forward_speed_mps_last200'], '.3f')} m/s, "
            f"weights {[round(w, 5) for w in p['final_weights']]}"
        )
    print(f"real-time factor {summary['real_time_factor']:.1f}, state {summary['state']}")
    print(trainer.run_dir)
    return 0 if summary["state"] == "finished" else 1


def cmd_bench(args: argparse.Namespace) -> int:
    from learning.bench import format_bench, run_bench

    cfg = build_config(args)
    result = run_bench(cfg, sim_s=args.sim_seconds, repeats=args.repeats)
    print(json.dumps(result) if args.json else format_bench(result))
    return 0


def cmd_experiment_list(args: argparse.Namespace) -> int:
    from learning.study import load_study, shipped

    for name, path in shipped().items():
        study = load_study(path)
        first = study.description.strip().split("\n")[0]
        print(f"{name:<16} {len(study.runs()):>4} runs  {first}")
        if args.verbose:
            print(f"{'':<16} {path}")
    return 0


def _progress_bar(study, folder, quiet: bool):
    """A tqdm bar over the experiment's runs, started at those already done, and the progress
    callback of :func:`learning.study.run_study` that moves it."""
    from tqdm import tqdm

    from learning.study import StudyFolder

    bar = tqdm(total=len(study.runs()), unit="run", dynamic_ncols=True, disable=quiet)
    bar.update(sum(1 for st in StudyFolder(folder, study).states().values() if st in ("finished", "failed")))

    def progress(result: dict, counts: dict) -> None:
        bar.set_postfix_str(", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
        bar.update(1)

    return bar, progress


def cmd_experiment_run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from learning.study import find_study, format_report, run_study, study_report

    study = find_study(args.experiment)
    folder = Path(args.out) if args.out else Path(args.experiments_dir) / study.name
    bar, progress = _progress_bar(study, folder, args.quiet)
    try:
        run_study(study, folder, engine=args.engine, jobs=args.jobs, address=args.address, progress=progress)
    finally:
        bar.close()
    if not args.quiet:
        print(format_report(study_report(folder)))
    print(folder)
    return 0


def cmd_experiment_report(args: argparse.Namespace) -> int:
    from learning.study import format_report, study_report, write_figures

    report = study_report(args.folder)
    if not args.no_figures:
        report["figures"] = write_figures(args.folder)
    print(json.dumps(report) if args.json else format_report(report))
    return 0


def _alias_run(args: argparse.Namespace, study, tags) -> list:
    """Run the experiment of ``reproduce`` or ``sweep`` into its folder with a progress bar (the
    folder is printed first, so a killed command can be resumed or reported); the runs' results."""
    from pathlib import Path

    from learning.sweep import run_alias

    folder = Path(args.experiments_dir) / study.name
    print(f"experiment {study.name}: {len(study.runs())} runs in {folder}", flush=True)
    bar, progress = _progress_bar(study, folder, args.quiet)
    try:
        return run_alias(study, tags, folder, args.engine, args.jobs, args.address, progress)
    finally:
        bar.close()


def cmd_reproduce(args: argparse.Namespace) -> int:
    from learning.sweep import (
        adaptation,
        format_adaptation,
        format_reproduction,
        reproduction_study,
        save_results,
    )

    cfg = build_config(args)  # checks every flag before anything runs
    seeds = list(range(args.seeds))
    study, tags = reproduction_study(config_overrides(args), seeds, not args.no_frozen_run)
    results = _alias_run(args, study, tags)
    runs = list(results)  # the runs alone: the tables below are appended to ``results``
    print(format_reproduction(runs))
    # The check itself (w3 None: each policy's own), then one control per --adaptation-w3 value.
    for w3 in ([None] if args.adaptation else []) + list(args.adaptation_w3 or ()):
        rows = adaptation(cfg, runs, jobs=args.jobs, w3=w3)
        print()
        print(format_adaptation(rows))
        results.append({"adaptation": rows} if w3 is None else {"adaptation_control": rows, "w3": w3})
    if args.out:
        save_results(results, args.out)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from learning.sweep import format_steering, judge_steering, parse_condition, save_results, steering_study

    build_config(args)  # checks every flag before anything runs
    conditions = [c.strip() for c in args.conditions.split(",") if c.strip()]
    if args.frictions is not None:
        conditions = [f"mu{mu:g}" for mu in args.frictions]
    for name in conditions:
        try:
            parse_condition(name)
        except ValueError as exc:
            raise ConfigError(f"--conditions: {exc}") from None
    offsets = list(args.offsets) if args.offsets is not None else None
    study, tags = steering_study(
        config_overrides(args),
        conditions,
        list(range(args.seeds)),
        args.offset_deg,
        args.run_duration,
        args.switch_s,
        offsets,
    )
    results = judge_steering(_alias_run(args, study, tags))
    print(format_steering(results, args.offset_deg))
    if args.out:
        save_results(results, args.out)
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from learning.replay import replay

    result = replay(args.run_dir, runs_dir=args.runs_dir)
    print(json.dumps(result, indent=2))
    return 0 if result["identical"] else 1


def _float_list(text: str) -> tuple[float, ...]:
    try:
        return tuple(_finite_float(part) for part in text.split(",") if part.strip())
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"a comma-separated list of numbers: {exc}") from None


def _drive_step(text: str) -> float:
    value = _finite_float(text)
    if not -0.3 <= value <= 0.3 or value == 0:
        raise argparse.ArgumentTypeError(f"a drive step in [-0.3, 0.3], not 0: got {value:g}")
    return value


def cmd_gait(args: argparse.Namespace) -> int:
    from learning.config import check_friction
    from learning.gait import (
        format_gait,
        format_step,
        format_wander,
        gait_scan,
        scan_runs,
        step_scan,
        wander_scan,
    )

    cfg = build_config(args)
    for mu in args.frictions:
        try:
            check_friction(mu)
        except ConfigError as exc:
            raise ConfigError(f"--frictions: {exc}") from None
    runs = scan_runs(args.frictions, args.differences, args.common)
    rows = gait_scan(cfg, runs, seconds=args.seconds, settle_s=args.settle_s, jobs=args.jobs)
    wander = (
        wander_scan(cfg, args.frictions, seeds=2, seconds=args.wander_seconds, jobs=args.jobs)
        if args.wander
        else None
    )
    step = step_scan(cfg, args.frictions, args.step, jobs=args.jobs) if args.step is not None else None
    if args.json:
        extra = ({"wander": wander} if wander is not None else {}) | (
            {"step": step} if step is not None else {}
        )
        print(json.dumps({"rows": rows} | extra))
    else:
        print(format_gait(rows, cfg.system.model.joint_range_rad))
        if wander is not None:
            print("\n" + format_wander(wander))
        if step is not None:
            print("\n" + format_step(step, cfg.learner.gamma))
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from server.app import serve

    return serve(args, config_overrides(args))


def add_engine_flags(p: argparse.ArgumentParser, runs_dir_alias: bool = True) -> None:
    """How an experiment runs and where its folder goes: the flags of ``experiment run``,
    ``reproduce`` and ``sweep``."""
    p.add_argument("--engine", choices=("local", "ray"), default="local")
    p.add_argument("--jobs", type=int, default=2, help="runs at once (local: processes; ray: CPUs started)")
    p.add_argument("--address", default=None, help="ray: join this cluster (auto, or HOST:PORT)")
    p.add_argument(
        "--experiments-dir",
        *(["--runs-dir"] if runs_dir_alias else []),
        dest="experiments_dir",
        default=f"{DEFAULT_RUNS_DIR}/experiments",
        metavar="DIR",
        help="where experiment folders go (default runs/experiments: the dashboard lists them)",
    )
    p.add_argument(
        "--quiet", action="store_true", help="no progress bar (and, for experiment run, no report)"
    )


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="snakecpg",
        description="CPG-actor-critic learning for a wheeled snake robot (MuJoCo + Ekeberg CPG).",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="run one headless training run and write its run folder")
    p.add_argument("--runs-dir", default=DEFAULT_RUNS_DIR, metavar="DIR")
    p.add_argument("--no-plots", action="store_true", help="skip weights.png / trajectory.png")
    p.add_argument(
        "--no-learning",
        dest=CONFIG_DEST + "learner.learning",
        action="store_false",
        default=argparse.SUPPRESS,
        help="freeze the weights (comparison run); the same as --no-learner.learning",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_config_flags(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("bench", help="cost of one simulated second: physics, CPG, training loop")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--sim-seconds", type=_finite_float, default=20.0, metavar="S")
    p.add_argument("--repeats", type=int, default=3)
    add_config_flags(p)
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("reproduce", help="the paper's experiment over seeds + a no-learning run")
    p.add_argument("--seeds", type=int, default=5, help="number of seeds (0..N-1)")
    add_engine_flags(p)
    p.add_argument("--out", metavar="FILE.json", help="write raw results")
    p.add_argument("--no-frozen-run", action="store_true", help="skip the run with learning disabled")
    p.add_argument(
        "--adaptation",
        action="store_true",
        help="also evaluate each run's policy before the friction change and its final one, frozen, "
        "at the final friction (does adapting pay?)",
    )
    p.add_argument(
        "--adaptation-w3",
        type=_float_list,
        default=None,
        metavar="W,W,...",
        help="also the adaptation check as a control, once per W: both policies with w3 set to W "
        "(e.g. 0.15, the band's top, the best common drive at friction 0.1 and 1), so the table "
        "shows what the steering gains' adaptation alone is worth, and its mean rewards the reward "
        "landscape over w3 with the learned steering",
    )
    add_config_flags(p)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("sweep", help="robust-steering sweep: 45 deg off, both sides, seeds")
    p.add_argument(
        "--conditions",
        default="mu1.0,mu0.1,switch1.0to0.1,switch0.1to1.0",
        help="muF (constant friction F) or switchFtoG (friction switch and re-target), comma-separated",
    )
    p.add_argument(
        "--frictions", type=_float_list, default=None, metavar="MU,MU,...", help="a grid: muF for each F"
    )
    p.add_argument(
        "--offsets",
        type=_float_list,
        default=None,
        metavar="D,D,...",
        help="signed start offsets from the target (deg); default +-offset-deg",
    )
    p.add_argument("--seeds", type=int, default=5, help="number of seeds (0..N-1); x2 sides")
    p.add_argument("--offset-deg", type=_finite_float, default=45.0)
    p.add_argument(
        "--run-duration",
        type=_finite_float,
        default=1000.0,
        help="seconds judged (after the switch, for switch conditions)",
    )
    p.add_argument(
        "--switch-s", type=_finite_float, default=500.0, help="time of the friction switch + re-target"
    )
    add_engine_flags(p)
    p.add_argument("--out", metavar="FILE.json", help="write raw results")
    add_config_flags(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("experiment", help="experiments as files: list, run (local pool or Ray), report")
    esub = p.add_subparsers(dest="experiment_command", required=True)
    e = esub.add_parser("list", help="the shipped experiments")
    e.add_argument("--verbose", action="store_true", help="also the file of each")
    e.set_defaults(func=cmd_experiment_list)
    e = esub.add_parser("run", help="run an experiment (resumable: finished runs are kept)")
    e.add_argument("experiment", metavar="FILE.toml|NAME", help="an experiment file, or a shipped name")
    e.add_argument("--out", default=None, metavar="DIR", help="the experiment folder (default DIR/NAME)")
    add_engine_flags(e, runs_dir_alias=False)
    e.set_defaults(func=cmd_experiment_run)
    e = esub.add_parser("report", help="statistics (and figures) of an experiment folder")
    e.add_argument("folder", metavar="DIR")
    e.add_argument("--json", action="store_true", help="one JSON object")
    e.add_argument("--no-figures", action="store_true", help="skip the figures")
    e.set_defaults(func=cmd_experiment_report)

    p = sub.add_parser("replay", help="re-run a run folder (config + recorded friction changes), compare")
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("--runs-dir", default=DEFAULT_RUNS_DIR, metavar="DIR", help="where the replay goes")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser(
        "gait", help="open-loop gait across frictions: speed, turn, wave amplitude, energy, reward, slip"
    )
    p.add_argument("--frictions", type=_float_list, default=SCAN_FRICTIONS, metavar="MU,MU,...")
    p.add_argument(
        "--differences",
        type=_float_list,
        default=SCAN_DIFFERENCES,
        metavar="D,D,...",
        help="left-minus-right drive differences around 0.5",
    )
    p.add_argument("--common", type=_float_list, default=SCAN_COMMON, metavar="U,U,...", help="common drives")
    p.add_argument("--seconds", type=_finite_float, default=30.0, help="measured after settling (sim s)")
    p.add_argument("--settle-s", type=_finite_float, default=5.0, help="left out at the start (sim s)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes")
    p.add_argument("--json", action="store_true", help='one JSON object {"rows": [...]} instead of the table')
    p.add_argument(
        "--wander",
        action="store_true",
        help="also: how far the straight crawl's heading wanders under the exploration noise "
        '(per friction, seeds 0-1; JSON key "wander")',
    )
    p.add_argument(
        "--wander-seconds", type=_finite_float, default=150.0, help="length of each wander run (sim s)"
    )
    p.add_argument(
        "--step",
        type=_drive_step,
        default=None,
        metavar="D",
        help="also: the answer to a common-drive step from 0.5 to 0.5 + D over 30 s (reward, speed, "
        'sum tau^2; per friction; JSON key "step"), when a higher drive pays',
    )
    add_config_flags(p)
    p.set_defaults(func=cmd_gait)

    p = sub.add_parser("serve", help="the live dashboard (FastAPI + viser) with a training run")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="bind address of the API and viser (default loopback; others need a token)",
    )
    p.add_argument("--port", type=int, default=8000, help="dashboard / API port (default 8000)")
    p.add_argument("--viser-port", type=int, default=8080, help="viser 3D scene port (default 8080)")
    p.add_argument("--runs-dir", default=DEFAULT_RUNS_DIR, metavar="DIR")
    p.add_argument("--no-autostart", action="store_true", help="start idle instead of training")
    p.add_argument(
        "--token", default=None, help="bearer token for state-changing requests (or env SNAKECPG_TOKEN)"
    )
    add_config_flags(p)  # the config of the runs the dashboard starts
    p.set_defaults(func=cmd_serve)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"snakecpg: config error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; the run folder's logs are complete up to now", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
