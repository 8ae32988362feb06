"""What each ``snakecpg`` command does: ``cmd_<name>(args)`` -> exit status.

The heavy packages (mujoco, numba, matplotlib, Ray) are imported inside the commands that need them,
so ``snakecpg --help`` and a bad flag answer at once.
"""

from __future__ import annotations

import argparse
import json

from snakecpg.learning.config.run import ConfigError
from snakecpg.server.cli.flags import build_config, config_overrides


def _fmt(value: float | None, spec: str) -> str:
    """``value`` formatted, or "n/a" for a statistic a phase too short to have (one row) lacks."""
    return "n/a" if value is None else format(value, spec)


def cmd_train(args: argparse.Namespace) -> int:
    from snakecpg.learning.run.trainer import train

    cfg = build_config(args)
    trainer, summary = train(cfg, runs_dir=args.runs_dir, plots=not args.no_plots, progress=not args.quiet)
    for p in summary["phases"]:
        print(
            f"phase {p['start_s']:.0f}-{p['end_s']:.0f} s, friction {p['friction']:g}: "
            f"|heading error| {_fmt(p['heading_error_deg_last200'], '.1f')} deg, "
            f"forward speed {_fmt(p['forward_speed_mps_last200'], '.3f')} m/s, "
            f"weights {[round(w, 5) for w in p['final_weights']]}"
        )
    print(f"real-time factor {summary['real_time_factor']:.1f}, state {summary['state']}")
    print(trainer.plant.run_dir)
    return 0 if summary["state"] == "finished" else 1


def cmd_bench(args: argparse.Namespace) -> int:
    from snakecpg.learning.studies.bench import format_bench, run_bench

    cfg = build_config(args)
    result = run_bench(cfg, sim_s=args.sim_seconds, repeats=args.repeats)
    print(json.dumps(result) if args.json else format_bench(result))
    return 0


def cmd_experiment_list(args: argparse.Namespace) -> int:
    from snakecpg.learning.experiments.catalog import shipped
    from snakecpg.learning.experiments.spec import load_experiment

    for name, path in shipped().items():
        experiment = load_experiment(path)
        first = experiment.description.strip().split("\n")[0]
        print(f"{name:<16} {len(experiment.runs()):>4} runs  {first}")
        if args.verbose:
            print(f"{'':<16} {path}")
    return 0


def _progress_bar(experiment, folder, quiet: bool):
    """A tqdm bar over the experiment's runs, started at those already done, and the progress
    callback of :func:`snakecpg.learning.experiments.running.run_experiment` that moves it."""
    from tqdm import tqdm

    from snakecpg.learning.experiments.running import ExperimentFolder

    bar = tqdm(total=len(experiment.runs()), unit="run", dynamic_ncols=True, disable=quiet)
    states = ExperimentFolder(folder, experiment).states().values()
    bar.update(sum(1 for st in states if st in ("finished", "failed")))

    def progress(result: dict, counts: dict) -> None:
        bar.set_postfix_str(", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
        bar.update(1)

    return bar, progress


def cmd_experiment_run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from snakecpg.learning.experiments.catalog import find_experiment
    from snakecpg.learning.experiments.running import run_experiment
    from snakecpg.learning.experiments.stats import experiment_report, format_report

    experiment = find_experiment(args.experiment)
    folder = Path(args.out) if args.out else Path(args.experiments_dir) / experiment.name
    bar, progress = _progress_bar(experiment, folder, args.quiet)
    try:
        run_experiment(
            experiment, folder, engine=args.engine, jobs=args.jobs, address=args.address, progress=progress
        )
    finally:
        bar.close()
    if not args.quiet:
        print(format_report(experiment_report(folder)))
    print(folder)
    return 0


def cmd_experiment_report(args: argparse.Namespace) -> int:
    from snakecpg.learning.experiments.figures import write_figures
    from snakecpg.learning.experiments.stats import experiment_report, format_report

    report = experiment_report(args.folder)
    if not args.no_figures:
        report["figures"] = write_figures(args.folder)
    print(json.dumps(report) if args.json else format_report(report))
    return 0


def _alias_run(args: argparse.Namespace, experiment, tags) -> list:
    """Run the experiment of ``reproduce`` or ``sweep`` into its folder with a progress bar (the
    folder is printed first, so a killed command can be resumed or reported); the runs' results."""
    from pathlib import Path

    from snakecpg.learning.experiments.running import run_alias

    folder = Path(args.experiments_dir) / experiment.name
    print(f"experiment {experiment.name}: {len(experiment.runs())} runs in {folder}", flush=True)
    bar, progress = _progress_bar(experiment, folder, args.quiet)
    try:
        return run_alias(experiment, tags, folder, args.engine, args.jobs, args.address, progress)
    finally:
        bar.close()


def cmd_reproduce(args: argparse.Namespace) -> int:
    from snakecpg.learning.experiments.reproduction import (
        adaptation,
        format_adaptation,
        format_reproduction,
        reproduction_experiment,
    )
    from snakecpg.learning.experiments.running import save_results

    cfg = build_config(args)  # checks every flag before anything runs
    seeds = list(range(args.seeds))
    experiment, tags = reproduction_experiment(config_overrides(args), seeds, not args.no_frozen_run)
    results = _alias_run(args, experiment, tags)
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
    from snakecpg.learning.experiments.running import save_results
    from snakecpg.learning.experiments.steering import (
        format_steering,
        judge_steering,
        parse_condition,
        steering_experiment,
    )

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
    experiment, tags = steering_experiment(
        config_overrides(args),
        conditions,
        list(range(args.seeds)),
        args.offset_deg,
        args.run_duration,
        args.switch_s,
        offsets,
    )
    results = judge_steering(_alias_run(args, experiment, tags))
    print(format_steering(results, args.offset_deg))
    if args.out:
        save_results(results, args.out)
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from snakecpg.learning.run.replay import replay

    result = replay(args.run_dir, runs_dir=args.runs_dir)
    print(json.dumps(result, indent=2))
    return 0 if result["identical"] else 1


def _check_frictions(frictions: list[float]) -> None:
    """ConfigError naming ``--frictions`` for a value outside the accepted friction range."""
    from snakecpg.learning.config.run import check_friction

    for mu in frictions:
        try:
            check_friction(mu)
        except ConfigError as exc:
            raise ConfigError(f"--frictions: {exc}") from None


def cmd_landscape(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from snakecpg.learning.config.records import from_record
    from snakecpg.learning.config.validate import merge
    from snakecpg.learning.record.files import read_config
    from snakecpg.learning.studies.landscape import (
        Policy,
        format_landscape,
        format_regrets,
        landscapes,
        policy_from_run,
    )
    from snakecpg.learning.studies.landscape_seeds import format_seed_summaries, seed_summaries
    from snakecpg.learning.studies.tables import table_plant, write_table

    if args.write_table:
        written = write_table(table_plant(build_config(args)), jobs=args.jobs)
        for mu, w3, best in zip(
            written["frictions"], written["best_w3"], written["best_in_band"], strict=True
        ):
            print(f"friction {mu:g}: best w3 {w3:+.3f}, best in band {best:+.4f}")
        return 0
    policies = []  # (config, policy): a run's policy at each time, or the weights given
    if args.run is not None:
        overrides = config_overrides(args)
        for run_dir in _run_folders(args.run):
            # The run's config as recorded, with the command line's config flags on top.
            cfg = from_record(merge(read_config(run_dir)["config"], overrides))
            for at in args.at or [None]:
                _, policy = policy_from_run(run_dir, at)
                policies.append((cfg, replace(policy, seed=cfg.seed)))
    else:
        if args.at is not None:
            raise ConfigError("--at: needs --run (the run to read the policy from)")
        if args.seeds < 1:
            raise ConfigError(f"--seeds: must be >= 1, got {args.seeds}")
        cfg = build_config(args)
        for seed in range(cfg.seed, cfg.seed + args.seeds):  # --seed: the first runs' seed
            policies.append((cfg, Policy((args.w1, args.w2, args.w3), seed)))
    _check_frictions(args.frictions or [])
    # The friction the run had then, or 1.0 for weights given, unless --frictions says.
    items = [
        (cfg, policy, mu)
        for cfg, policy in policies
        for mu in args.frictions or [policy.friction if policy.friction is not None else 1.0]
    ]
    results = landscapes(items, args.points, args.settle_s, args.seconds, jobs=args.jobs)
    if args.run is None and args.seeds > 1:
        summaries = seed_summaries(results)
        if args.json:
            print(json.dumps({"landscapes": results, "summaries": summaries}))
        else:
            print(format_seed_summaries(summaries))
        return 0
    if args.json:
        print(json.dumps({"landscapes": results}))
    else:
        print("\n\n".join(format_landscape(r) for r in results))
        if len(results) > 1:
            print("\n" + format_regrets(results))
    return 0


def _run_folders(paths: list[str]) -> list[str]:
    """Each path as given, or for an experiment folder (one with experiment.json) its run folders."""
    from pathlib import Path

    from snakecpg.learning.experiments.running import EXPERIMENT_FILE, RUNS_SUBDIR, read_experiment_record

    out = []
    for path in paths:
        folder = Path(path)
        if (folder / EXPERIMENT_FILE).is_file():
            doc = read_experiment_record(folder)
            out += [str(folder / RUNS_SUBDIR / run["run_id"]) for run in doc.get("runs", [])]
        else:
            out.append(path)
    return out


def cmd_baseline(args: argparse.Namespace) -> int:
    from snakecpg.learning.studies.baseline import main as baseline_main

    return baseline_main(args.args, prog="snakecpg baseline")


def cmd_gait(args: argparse.Namespace) -> int:
    from snakecpg.learning.studies.gait import (
        format_gait,
        format_step,
        format_wander,
        gait_scan,
        scan_runs,
        step_scan,
        wander_scan,
    )

    cfg = build_config(args)
    _check_frictions(args.frictions)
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


def _check_angles(angles: tuple[float, ...]) -> None:
    """ConfigError naming ``--angles`` for an angle outside (-90, 90) deg: the strip's width along
    the heading is its width / cos(angle)."""
    for angle in angles:
        if not -90.0 < angle < 90.0:
            raise ConfigError(f"--angles: an angle must be in (-90, 90) deg, got {angle:g}")


def cmd_straddle(args: argparse.Namespace) -> int:
    from snakecpg.learning.studies.straddle import format_straddle, straddle_table

    cfg = build_config(args)
    _check_frictions(args.frictions)
    _check_angles(args.angles)
    rows = straddle_table(args.frictions, args.angles, jobs=args.jobs, cfg=cfg)
    print(json.dumps({"rows": rows}) if args.json else format_straddle(rows))
    return 0


def cmd_ablation(args: argparse.Namespace) -> int:
    from snakecpg.learning.studies.ablation import ablation_rows, format_ablation

    rows = ablation_rows(args.folder)
    print(json.dumps({"rows": rows}) if args.json else format_ablation(rows))
    return 0


def cmd_film(args: argparse.Namespace) -> int:
    """Run the film in a Python of its own (:func:`snakecpg.learning.studies.film.film_process`: this
    one has imported MuJoCo already, and a machine without a display renders through EGL)."""
    import subprocess

    from snakecpg.learning.studies.film import film_argv, film_process

    cmd, env = film_process(film_argv(args))
    return subprocess.run(cmd, env=env).returncode


def cmd_serve(args: argparse.Namespace) -> int:
    from snakecpg.server.app import serve

    return serve(args, config_overrides(args))
