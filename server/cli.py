"""The ``snakecpg`` command: train, bench, reproduce, sweep (and serve, the dashboard).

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
    ExperimentConfig,
    from_dict,
    load_toml,
    merge,
    parse_schedule,
)

DEFAULT_RUNS_DIR = "runs"


def build_config(args: argparse.Namespace) -> ExperimentConfig:
    """The config from ``--config FILE.toml`` (if any) with the command-line overrides applied.

    Raises :class:`ConfigError` naming the bad field, before any simulation starts.
    """
    data = load_toml(args.config) if getattr(args, "config", None) else {}
    overrides: dict = {}
    if getattr(args, "duration", None) is not None:
        overrides["duration_s"] = args.duration
    if getattr(args, "seed", None) is not None:
        overrides["seed"] = args.seed
    if getattr(args, "friction_schedule", None) is not None:
        overrides["friction_schedule"] = [list(e) for e in parse_schedule(args.friction_schedule)]
    if getattr(args, "target_heading_deg", None) is not None:
        overrides["target_heading_deg"] = args.target_heading_deg
    if getattr(args, "initial_heading_deg", None) is not None:
        overrides["initial_heading_deg"] = args.initial_heading_deg
    if getattr(args, "no_learning", False):
        overrides["learner"] = {"learning": False}
    data = merge(data, overrides)
    return from_dict(ExperimentConfig, data)


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return value


def _add_config_args(p: argparse.ArgumentParser, duration_default: str) -> None:
    p.add_argument("--config", metavar="FILE.toml", help="TOML file with config overrides")
    p.add_argument(
        "--duration", type=_finite_float, metavar="S", help=f"simulated seconds (default {duration_default})"
    )
    p.add_argument("--seed", type=int, metavar="N", help="random seed (default 0)")
    p.add_argument(
        "--friction-schedule",
        metavar='"0:1.0,1000:0.1"',
        help="time:friction pairs (default the paper's 0:1.0,1000:0.1)",
    )
    p.add_argument(
        "--target-heading-deg",
        type=_finite_float,
        metavar="D",
        help="target direction, degrees from +x (default 0)",
    )
    p.add_argument(
        "--initial-heading-deg",
        type=_finite_float,
        metavar="D",
        help="initial heading, degrees from +x (default: the target)",
    )


def cmd_train(args: argparse.Namespace) -> int:
    from learning.experiment import run_experiment

    cfg = build_config(args)
    trainer, summary = run_experiment(
        cfg, runs_dir=args.runs_dir, plots=not args.no_plots, progress=not args.quiet
    )
    for p in summary["phases"]:
        err = p["heading_error_deg_last200"]
        speed = p["forward_speed_mps_last200"]
        print(
            f"phase {p['start_s']:.0f}-{p['end_s']:.0f} s, friction {p['friction']:g}: "
            f"|heading error| {err:.1f} deg, forward speed {speed:.3f} m/s, "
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


def cmd_reproduce(args: argparse.Namespace) -> int:
    from learning.sweep import format_reproduction, reproduction, save_results

    cfg = build_config(args)
    results = reproduction(cfg, seeds=list(range(args.seeds)), jobs=args.jobs, runs_dir=args.runs_dir)
    print(format_reproduction(results))
    if args.out:
        save_results(results, args.out)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from learning.sweep import STEERING_CONDITIONS, format_steering, save_results, steering_sweep

    cfg = build_config(args)
    conditions = args.conditions.split(",")
    unknown = [c for c in conditions if c not in STEERING_CONDITIONS]
    if unknown:
        raise ConfigError(f"--conditions: unknown {unknown}; choose from {', '.join(STEERING_CONDITIONS)}")
    results = steering_sweep(
        cfg,
        conditions,
        seeds=list(range(args.seeds)),
        offset_deg=args.offset_deg,
        duration_s=args.run_duration,
        switch_s=args.switch_s,
        jobs=args.jobs,
        runs_dir=args.runs_dir,
    )
    print(format_steering(results, args.offset_deg))
    if args.out:
        save_results(results, args.out)
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from learning.replay import replay

    result = replay(args.run_dir, runs_dir=args.runs_dir)
    print(json.dumps(result, indent=2))
    return 0 if result["identical"] else 1


def cmd_gait(args: argparse.Namespace) -> int:
    from learning.sweep import format_gait, gait_table

    cfg = build_config(args)
    print(format_gait(gait_table(cfg, seconds=args.seconds)))
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from server.app import serve

    return serve(args)


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="snakecpg",
        description="CPG-actor-critic learning for a wheeled snake robot (MuJoCo + Ekeberg CPG).",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="run one headless training run and write its run folder")
    _add_config_args(p, "3000")
    p.add_argument("--runs-dir", default=DEFAULT_RUNS_DIR, metavar="DIR")
    p.add_argument("--no-plots", action="store_true", help="skip weights.png / trajectory.png")
    p.add_argument("--no-learning", action="store_true", help="freeze the weights (comparison run)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("bench", help="cost of one simulated second: physics, CPG, training loop")
    p.add_argument("--config", metavar="FILE.toml")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--sim-seconds", type=_finite_float, default=20.0, metavar="S")
    p.add_argument("--repeats", type=int, default=3)
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("reproduce", help="the paper's experiment over seeds + a no-learning run")
    _add_config_args(p, "3000")
    p.add_argument("--seeds", type=int, default=5, help="number of seeds (0..N-1)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes")
    p.add_argument("--runs-dir", default=None, metavar="DIR", help="also keep each run's folder")
    p.add_argument("--out", metavar="FILE.json", help="write raw results")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("sweep", help="robust-steering sweep: 45 deg off, both sides, seeds")
    _add_config_args(p, "per condition")
    p.add_argument("--conditions", default="mu1.0,mu0.1,switch1.0to0.1,switch0.1to1.0")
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
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--runs-dir", default=None, metavar="DIR")
    p.add_argument("--out", metavar="FILE.json")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("replay", help="re-run a run folder (config + recorded friction changes), compare")
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("--runs-dir", default=DEFAULT_RUNS_DIR, metavar="DIR", help="where the replay goes")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("gait", help="open-loop gait table: speed and turn rate vs drive difference")
    p.add_argument("--config", metavar="FILE.toml")
    p.add_argument("--seconds", type=_finite_float, default=25.0)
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
    p.add_argument("--config", metavar="FILE.toml", help="config of the runs the dashboard starts")
    p.add_argument("--no-autostart", action="store_true", help="start idle instead of training")
    p.add_argument(
        "--token", default=None, help="bearer token for state-changing requests (or env SNAKECPG_TOKEN)"
    )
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
