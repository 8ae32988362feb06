"""The ``snakecpg`` command's parser: every sub-command, its own flags and the generated config flags.

One function a command (``_add_train``, ...) adds its parser, its own flags and the function that runs
it; :func:`make_parser` calls them in the order ``snakecpg --help`` lists them.
"""

from __future__ import annotations

import argparse

from snakecpg.learning.studies.gait import SCAN_COMMON, SCAN_DIFFERENCES, SCAN_FRICTIONS
from snakecpg.learning.studies.landscape import DEFAULT_POINTS, DEFAULT_SECONDS, DEFAULT_SETTLE_S
from snakecpg.learning.studies.straddle import ANGLES_DEG, FRICTIONS
from snakecpg.server.cli.commands import (
    cmd_ablation,
    cmd_baseline,
    cmd_bench,
    cmd_experiment_list,
    cmd_experiment_report,
    cmd_experiment_run,
    cmd_film,
    cmd_gait,
    cmd_landscape,
    cmd_replay,
    cmd_reproduce,
    cmd_serve,
    cmd_straddle,
    cmd_sweep,
    cmd_train,
)
from snakecpg.server.cli.flags import (
    CONFIG_DEST,
    DEFAULT_RUNS_DIR,
    add_config_flags,
    drive_step,
    finite_float,
    float_list,
)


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
    """The ``snakecpg`` parser: one sub-command per ``_add_*`` below, in this order."""
    parser = argparse.ArgumentParser(
        prog="snakecpg",
        description="CPG-actor-critic learning for a wheeled snake robot (MuJoCo + Ekeberg CPG).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    _add_train(sub)
    _add_bench(sub)
    _add_reproduce(sub)
    _add_sweep(sub)
    _add_experiment(sub)
    _add_replay(sub)
    _add_gait(sub)
    _add_landscape(sub)
    _add_straddle(sub)
    _add_ablation(sub)
    _add_film(sub)
    _add_baseline(sub)
    _add_serve(sub)
    return parser


def _add_train(sub: argparse._SubParsersAction) -> None:
    """``snakecpg train``: one headless training run."""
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


def _add_bench(sub: argparse._SubParsersAction) -> None:
    """``snakecpg bench``: the cost of one simulated second."""
    p = sub.add_parser("bench", help="cost of one simulated second: physics, CPG, training loop")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--sim-seconds", type=finite_float, default=20.0, metavar="S")
    p.add_argument("--repeats", type=int, default=3)
    add_config_flags(p)
    p.set_defaults(func=cmd_bench)


def _add_reproduce(sub: argparse._SubParsersAction) -> None:
    """``snakecpg reproduce``: the paper's experiment over seeds."""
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
        type=float_list,
        default=None,
        metavar="W,W,...",
        help="also the adaptation check as a control, once per W: both policies with w3 set to W "
        "(e.g. 0.15, the band's top, the best common drive at friction 0.1 and 1), so the table "
        "shows what the steering gains' adaptation alone is worth, and its mean rewards the reward "
        "landscape over w3 with the learned steering",
    )
    add_config_flags(p)
    p.set_defaults(func=cmd_reproduce)


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    """``snakecpg sweep``: the robust-steering experiment."""
    p = sub.add_parser("sweep", help="robust-steering sweep: 45 deg off, both sides, seeds")
    p.add_argument(
        "--conditions",
        default="mu1.0,mu0.1,switch1.0to0.1,switch0.1to1.0",
        help="muF (constant friction F) or switchFtoG (friction switch and re-target), comma-separated",
    )
    p.add_argument(
        "--frictions", type=float_list, default=None, metavar="MU,MU,...", help="a grid: muF for each F"
    )
    p.add_argument(
        "--offsets",
        type=float_list,
        default=None,
        metavar="D,D,...",
        help="signed start offsets from the target (deg); default +-offset-deg",
    )
    p.add_argument("--seeds", type=int, default=5, help="number of seeds (0..N-1); x2 sides")
    p.add_argument("--offset-deg", type=finite_float, default=45.0)
    p.add_argument(
        "--run-duration",
        type=finite_float,
        default=1000.0,
        help="seconds judged (after the switch, for switch conditions)",
    )
    p.add_argument(
        "--switch-s", type=finite_float, default=500.0, help="time of the friction switch + re-target"
    )
    add_engine_flags(p)
    p.add_argument("--out", metavar="FILE.json", help="write raw results")
    add_config_flags(p)
    p.set_defaults(func=cmd_sweep)


def _add_experiment(sub: argparse._SubParsersAction) -> None:
    """``snakecpg experiment``: experiments as files, and its sub-commands list, run and report."""
    p = sub.add_parser("experiment", help="experiments as files: list, run (local pool or Ray), report")
    esub = p.add_subparsers(dest="experiment_command", required=True)
    _add_experiment_list(esub)
    _add_experiment_run(esub)
    _add_experiment_report(esub)


def _add_experiment_list(esub: argparse._SubParsersAction) -> None:
    """``snakecpg experiment list``: the shipped experiments."""
    e = esub.add_parser("list", help="the shipped experiments")
    e.add_argument("--verbose", action="store_true", help="also the file of each")
    e.set_defaults(func=cmd_experiment_list)


def _add_experiment_run(esub: argparse._SubParsersAction) -> None:
    """``snakecpg experiment run``: an experiment run (resumable)."""
    e = esub.add_parser("run", help="run an experiment (resumable: finished runs are kept)")
    e.add_argument("experiment", metavar="FILE.toml|NAME", help="an experiment file, or a shipped name")
    e.add_argument("--out", default=None, metavar="DIR", help="the experiment folder (default DIR/NAME)")
    add_engine_flags(e, runs_dir_alias=False)
    e.set_defaults(func=cmd_experiment_run)


def _add_experiment_report(esub: argparse._SubParsersAction) -> None:
    """``snakecpg experiment report``: an experiment folder's statistics and figures."""
    e = esub.add_parser("report", help="statistics (and figures) of an experiment folder")
    e.add_argument("folder", metavar="DIR")
    e.add_argument("--json", action="store_true", help="one JSON object")
    e.add_argument("--no-figures", action="store_true", help="skip the figures")
    e.set_defaults(func=cmd_experiment_report)


def _add_replay(sub: argparse._SubParsersAction) -> None:
    """``snakecpg replay``: a run folder run again and compared."""
    p = sub.add_parser("replay", help="re-run a run folder (config + recorded friction changes), compare")
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("--runs-dir", default=DEFAULT_RUNS_DIR, metavar="DIR", help="where the replay goes")
    p.set_defaults(func=cmd_replay)


def _add_gait(sub: argparse._SubParsersAction) -> None:
    """``snakecpg gait``: the open-loop gait across frictions."""
    p = sub.add_parser(
        "gait", help="open-loop gait across frictions: speed, turn, wave amplitude, energy, reward, slip"
    )
    p.add_argument("--frictions", type=float_list, default=SCAN_FRICTIONS, metavar="MU,MU,...")
    p.add_argument(
        "--differences",
        type=float_list,
        default=SCAN_DIFFERENCES,
        metavar="D,D,...",
        help="left-minus-right drive differences around 0.5",
    )
    p.add_argument("--common", type=float_list, default=SCAN_COMMON, metavar="U,U,...", help="common drives")
    p.add_argument("--seconds", type=finite_float, default=30.0, help="measured after settling (sim s)")
    p.add_argument("--settle-s", type=finite_float, default=5.0, help="left out at the start (sim s)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes")
    p.add_argument("--json", action="store_true", help='one JSON object {"rows": [...]} instead of the table')
    p.add_argument(
        "--wander",
        action="store_true",
        help="also: how far the straight crawl's heading wanders under the exploration noise "
        '(per friction, seeds 0-1; JSON key "wander")',
    )
    p.add_argument(
        "--wander-seconds", type=finite_float, default=150.0, help="length of each wander run (sim s)"
    )
    p.add_argument(
        "--step",
        type=drive_step,
        default=None,
        metavar="D",
        help="also: the answer to a common-drive step from 0.5 to 0.5 + D over 30 s (reward, speed, "
        'sum tau^2; per friction; JSON key "step"), when a higher drive pays',
    )
    add_config_flags(p)
    p.set_defaults(func=cmd_gait)


def _add_landscape(sub: argparse._SubParsersAction) -> None:
    """``snakecpg landscape``: the frozen reward over w3 and a policy's regret."""
    p = sub.add_parser(
        "landscape",
        help="the frozen reward over w3 across the drive band for a policy's steering, and its regret",
    )
    p.add_argument(
        "--frictions",
        type=float_list,
        default=None,
        metavar="MU,MU,...",
        help="frictions to measure at (default: 1.0, or with --run the friction the run had at --at)",
    )
    p.add_argument("--w1", type=finite_float, default=0.0, help="steering weight w1 (without --run)")
    p.add_argument("--w2", type=finite_float, default=0.0, help="steering weight w2 (without --run)")
    p.add_argument("--w3", type=finite_float, default=0.0, help="the policy's own w3 (without --run)")
    p.add_argument(
        "--seeds",
        type=int,
        default=1,
        metavar="N",
        help="without --run: measure at N seeds from --seed on and summarise them (the mean at each "
        "w3 with its 95%% interval, the best w3 and the w3 the seeds cannot tell from it)",
    )
    p.add_argument(
        "--run",
        action="append",
        default=None,
        metavar="RUN_DIR",
        help="take the policy, config and seed from this run folder (its weights at --at); "
        "repeat it for several runs, or give an experiment folder for all its runs",
    )
    p.add_argument(
        "--at",
        type=float_list,
        default=None,
        metavar="T,T,...",
        help="with --run: the sim times (s) of the policies (default: the run's end)",
    )
    p.add_argument(
        "--points", type=int, default=DEFAULT_POINTS, help="w3 values across the band, its ends included"
    )
    p.add_argument(
        "--seconds", type=finite_float, default=DEFAULT_SECONDS, help="averaged per frozen run (sim s)"
    )
    p.add_argument(
        "--settle-s", type=finite_float, default=DEFAULT_SETTLE_S, help="left out at the start (sim s)"
    )
    p.add_argument("--jobs", type=int, default=2, help="worker processes")
    p.add_argument("--json", action="store_true", help='one JSON object {"landscapes": [...]}')
    p.add_argument(
        "--write-table",
        action="store_true",
        help="remake the shipped table of best w3 across frictions (the page's display aid) of the "
        "plant of the config (--config: configs/ideal-plant.toml or the default, the faithful plant): "
        "learning/studies/landscape_table_<plant>.json, measured at 3 seeds, 7 frictions, 13 points "
        "(about 49,000 sim s); the other flags but --jobs are not used",
    )
    add_config_flags(p)
    p.set_defaults(func=cmd_landscape)


def _add_straddle(sub: argparse._SubParsersAction) -> None:
    """``snakecpg straddle``: how far a strip of another friction pushes the open-loop crawl aside."""
    p = sub.add_parser(
        "straddle", help="how far a strip of another friction turns and shifts the open-loop crawl"
    )
    p.add_argument(
        "--frictions",
        type=float_list,
        default=FRICTIONS,
        metavar="MU,MU,...",
        help="the strips' frictions (the floor around them: 1.0)",
    )
    p.add_argument(
        "--angles",
        type=float_list,
        default=ANGLES_DEG,
        metavar="A,A,...",
        help="the strips' edges turned from square to the heading (deg, in (-90, 90))",
    )
    p.add_argument("--jobs", type=int, default=2, help="worker processes")
    p.add_argument("--json", action="store_true", help='one JSON object {"rows": [...]} instead of the table')
    add_config_flags(p)
    p.set_defaults(func=cmd_straddle)


def _add_ablation(sub: argparse._SubParsersAction) -> None:
    """``snakecpg ablation``: an ablation experiment's table."""
    p = sub.add_parser(
        "ablation",
        help="an ablation experiment's table (ablation-cumulative, ablation-leave-one-out, "
        "controls-w3-fixed): per case, the seeds holding the heading, w3, the steering error and the "
        "normalised regret at each phase's end with 95 %% intervals, and the measured differences "
        "from the case above",
    )
    p.add_argument("folder", metavar="DIR", help="the experiment folder")
    p.add_argument("--json", action="store_true", help='one JSON object {"rows": [...]} instead of the table')
    p.set_defaults(func=cmd_ablation)


def _add_film(sub: argparse._SubParsersAction) -> None:
    """``snakecpg film``: a run as an mp4."""
    from snakecpg.learning.studies.film import add_film_arguments

    p = sub.add_parser(
        "film",
        help="a run, or a stretch of it, as an mp4: the snake from its pose log (interpolated), the "
        "floor's patches, the sim time, friction, weights and reward (rendered in a Python of its own "
        "with MUJOCO_GL=egl unless MUJOCO_GL is set)",
    )
    add_film_arguments(p)
    p.set_defaults(func=cmd_film)


def _add_baseline(sub: argparse._SubParsersAction) -> None:
    """``snakecpg baseline``: its arguments go whole to its own parser (``--help`` included)."""
    p = sub.add_parser(
        "baseline",
        help="PPO (stable-baselines3) beside the two learners on the paper's task: run, report",
        add_help=False,
    )
    p.add_argument("args", nargs=argparse.REMAINDER, help="run --out DIR [...] | report DIR (see --help)")
    p.set_defaults(func=cmd_baseline)


def _add_serve(sub: argparse._SubParsersAction) -> None:
    """``snakecpg serve``: the live dashboard."""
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
