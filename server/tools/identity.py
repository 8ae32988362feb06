"""The byte-identity check for changes that must not change behaviour: record, change, compare.

``python -m snakecpg.server.tools.identity record DIR [--also "FLAGS"]... [--studies]`` writes into DIR:

* ``run.json``: the sha256 of a 300 s run's metrics.csv, events.jsonl, pose.bin and motoneurons.bin
  (``snakecpg train --duration 300 --seed 3 --friction-schedule "0:1.0,150:0.1"``, run as a
  subprocess of the command line) and of its resolved config (config.json's ``config``); each
  ``--also=FLAGS`` adds the same run with those flags too (e.g. ``--also="--learner.drive-rule paper
  --system.model.wheel-model capsule"``), its keys prefixed by the flags;
* ``--base=FLAGS`` gives every run and study those flags, under the same keys (a changed default
  compared with the old one: ``--base="--config configs/ideal-plant.toml"`` against a record made
  before the faithful plant was the default);
* with ``--studies``, ``studies.json``: the sha256 of the standard output of ``snakecpg gait --json``,
  of ``snakecpg gait --json --frictions 0.1,1 --wander --step 0.1`` and of ``snakecpg landscape
  --json`` (about 4 minutes on 2 cores);
* ``openapi.json``: the app's OpenAPI schema;
* ``cli.json``: every command and sub-command with its flags (option strings, defaults, choices);
* ``digests.json``: each shipped experiment's digest (its run ids and whole configs) and run count.

``python -m snakecpg.server.tools.identity compare BEFORE AFTER`` says what differs: the run's files (must be
identical), API paths and methods, schema names and their structure (descriptions and titles are
compared apart: they are documentation), flags (new ones allowed, none gone or changed), digests, and
the studies' outputs where both records have them.
It exits 1 on a difference that is not an addition. Record on the old commit (``git worktree add``)
with this file run by path and ``PYTHONPATH`` set to the old tree; it imports only names both have,
under the old tree's layout (a tree from before the ``snakecpg`` package has top-level ``server`` and
``learning``: :func:`package`).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import importlib.util
import json
import os
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

RUN_ARGS = ["--duration", "300", "--seed", "3", "--friction-schedule", "0:1.0,150:0.1"]
RUN_FILES = ("metrics.csv", "events.jsonl", "pose.bin", "motoneurons.bin")
DOC_KEYS = ("description", "title", "summary")
"""Schema keys that hold documentation, compared apart from the structure."""


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def package() -> str:
    """The prefix of the recorded tree's module names: ``"snakecpg."``, or ``""`` for a tree from
    before the snakecpg package (its top-level ``server`` on ``sys.path``, with no ``snakecpg/`` beside
    it)."""
    spec = importlib.util.find_spec("server")  # only a checkout on sys.path (PYTHONPATH, cwd) has one
    if spec is not None and spec.origin and not (Path(spec.origin).parent.parent / "snakecpg").is_dir():
        return ""
    return "snakecpg."


def _module(name: str) -> Any:
    return importlib.import_module(package() + name)


STUDIES = {
    "gait": ["gait", "--json"],
    "gait --frictions 0.1,1 --wander --step 0.1": [
        "gait",
        "--json",
        "--frictions",
        "0.1,1",
        "--wander",
        "--step",
        "0.1",
    ],
    "landscape": ["landscape", "--json"],
}
"""The studies whose standard output ``--studies`` records (each a ``snakecpg`` command line)."""


def _command(args: list[str]) -> list[str]:
    return [sys.executable, "-m", package() + "server.cli", *args]


def record_studies(base: list[str] | None = None) -> dict[str, str]:
    out = {}
    for name, args in STUDIES.items():
        done = subprocess.run(_command([*args, *(base or [])]), capture_output=True, env=os.environ.copy())
        if done.returncode != 0:
            raise RuntimeError(f"snakecpg {' '.join(args)} failed:\n{done.stderr.decode()}")
        out[name] = _sha(done.stdout)
    return out


def record_run(out: Path, extra: list[str] | None = None) -> dict[str, str]:
    with tempfile.TemporaryDirectory() as runs:
        cmd = _command(["train", *RUN_ARGS, *(extra or []), "--runs-dir", runs, "--quiet"])
        done = subprocess.run([*cmd, "--no-plots"], capture_output=True, text=True, env=os.environ.copy())
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stderr}")
        (run_dir,) = Path(runs).iterdir()
        doc = {name: _sha((run_dir / name).read_bytes()) for name in RUN_FILES}
        config = json.loads((run_dir / "config.json").read_text())["config"]
        doc["config.json:config"] = _sha(json.dumps(config, sort_keys=True).encode())
    return doc


def record_cli() -> dict[str, Any]:
    try:
        make_parser = _module("server.cli.parser").make_parser
    except ImportError:  # a tree from before server/cli/ was a package
        make_parser = _module("server.cli").make_parser
    out: dict[str, Any] = {}

    def walk(parser: argparse.ArgumentParser, name: str) -> None:
        flags = {}
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub_name, sub in action.choices.items():
                    walk(sub, f"{name} {sub_name}".strip())
                continue
            key = " ".join(action.option_strings) or action.dest
            default = action.default if action.default is not argparse.SUPPRESS else "SUPPRESS"
            flags[key] = {
                "default": repr(default),
                "choices": repr(action.choices),
                "nargs": repr(action.nargs),
            }
        out[name or "snakecpg"] = flags

    walk(make_parser(), "")
    return out


def record_digests() -> dict[str, Any]:
    load = _module("learning.experiments.spec").load_experiment
    shipped = _module("learning.experiments.catalog").shipped
    return {name: [load(path).digest(), len(load(path).runs())] for name, path in shipped().items()}


def record(out: Path, also: list[str] | None = None, studies: bool = False, base: str = "") -> None:
    app = _module("server.app")
    Settings, create_app = app.Settings, app.create_app
    out.mkdir(parents=True, exist_ok=True)
    (out / "openapi.json").write_text(json.dumps(create_app(Settings(autostart=False)).openapi(), indent=1))
    (out / "cli.json").write_text(json.dumps(record_cli(), indent=1, sort_keys=True))
    (out / "digests.json").write_text(json.dumps(record_digests(), indent=1, sort_keys=True))
    flags0 = shlex.split(base)
    runs = record_run(out, flags0)
    for flags in also or []:
        runs.update({f"{flags}: {k}": v for k, v in record_run(out, [*flags0, *shlex.split(flags)]).items()})
    (out / "run.json").write_text(json.dumps(runs, indent=1, sort_keys=True))
    if studies:
        (out / "studies.json").write_text(json.dumps(record_studies(flags0), indent=1, sort_keys=True))
    print(f"recorded {out}")


# ---------------------------------------------------------------------- comparing
def _split_docs(node: Any, path: str, docs: dict[str, Any]) -> Any:
    """``node`` without its documentation keys (collected into ``docs`` by path)."""
    if isinstance(node, dict):
        out = {}
        for key, value in node.items():
            if key in DOC_KEYS and isinstance(value, str):
                docs[f"{path}.{key}"] = value
            else:
                out[key] = _split_docs(value, f"{path}.{key}", docs)
        return out
    if isinstance(node, list):
        return [_split_docs(v, f"{path}[{i}]", docs) for i, v in enumerate(node)]
    return node


def compare_openapi(before: dict, after: dict) -> tuple[list[str], list[str]]:
    """(differences, additions) of two OpenAPI documents."""
    diffs, added = [], []
    for path, ops in before["paths"].items():
        if path not in after["paths"]:
            diffs.append(f"path gone: {path}")
            continue
        for method, op in ops.items():
            new = after["paths"][path].get(method)
            if new is None:
                diffs.append(f"method gone: {method.upper()} {path}")
                continue
            d0: dict[str, Any] = {}
            d1: dict[str, Any] = {}
            if _split_docs(op, "", d0) != _split_docs(new, "", d1):
                diffs.append(f"operation changed: {method.upper()} {path}")
    added += [f"path added: {p}" for p in after["paths"] if p not in before["paths"]]
    schemas0, schemas1 = before["components"]["schemas"], after["components"]["schemas"]
    docs_changed = 0
    for name, schema in schemas0.items():
        if name not in schemas1:
            diffs.append(f"schema gone: {name}")
            continue
        d0, d1 = {}, {}
        if _split_docs(schema, name, d0) != _split_docs(schemas1[name], name, d1):
            diffs.append(f"schema changed: {name}")
        docs_changed += sum(1 for k in d0.keys() | d1.keys() if d0.get(k) != d1.get(k))
    added += [f"schema added: {n}" for n in schemas1 if n not in schemas0]
    added.append(f"documentation strings changed: {docs_changed}")
    return diffs, added


def compare_hashes(before: dict[str, str], after: dict[str, str], what: str) -> list[str]:
    """Print each of ``before``'s hashes as same or DIFFERENT in ``after``; the differences."""
    diffs = []
    for name, sha in before.items():
        same = after.get(name) == sha
        print(f"{'same' if same else 'DIFFERENT'}  {sha}  {what}{name}")
        if not same:
            diffs.append(f"{what}{name}: {sha} -> {after.get(name)}")
    return diffs


def compare(before: Path, after: Path) -> int:
    diffs: list[str] = []
    notes: list[str] = []
    run0, run1 = (json.loads((d / "run.json").read_text()) for d in (before, after))
    diffs += compare_hashes(run0, run1, "")
    api_diffs, api_notes = compare_openapi(
        *(json.loads((d / "openapi.json").read_text()) for d in (before, after))
    )
    diffs += api_diffs
    notes += api_notes
    cli0, cli1 = (json.loads((d / "cli.json").read_text()) for d in (before, after))
    for command, flags in cli0.items():
        if command not in cli1:
            diffs.append(f"command gone: {command}")
            continue
        for flag, spec in flags.items():
            if flag not in cli1[command]:
                diffs.append(f"flag gone: {command} {flag}")
            elif cli1[command][flag] != spec:
                diffs.append(f"flag changed: {command} {flag}: {spec} -> {cli1[command][flag]}")
        notes += [f"flag added: {command} {f}" for f in cli1[command] if f not in flags]
    notes += [f"command added: {c}" for c in cli1 if c not in cli0]
    dig0, dig1 = (json.loads((d / "digests.json").read_text()) for d in (before, after))
    for name, value in dig0.items():
        if dig1.get(name) != value:
            diffs.append(f"experiment {name}: {value} -> {dig1.get(name)}")
    if (before / "studies.json").is_file() and (after / "studies.json").is_file():
        st0, st1 = (json.loads((d / "studies.json").read_text()) for d in (before, after))
        diffs += compare_hashes(st0, st1, "snakecpg ")
    n_paths = len(json.loads((before / "openapi.json").read_text())["paths"])
    print(f"API: {n_paths} paths compared; CLI: {len(cli0)} commands; experiments: {len(dig0)} digests")
    for line in notes:
        print(f"note: {line}")
    for line in diffs:
        print(f"DIFF: {line}")
    print("identical (additions only)" if not diffs else f"{len(diffs)} difference(s)")
    return 1 if diffs else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m snakecpg.server.tools.identity", description=__doc__.split("\n")[0]
    )
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("record", help="record the run, schema, flags and digests")
    p.add_argument("dir", type=Path)
    p.add_argument(
        "--also",
        action="append",
        default=[],
        metavar="FLAGS",
        help="also record the run with these train flags (one string, given as --also=FLAGS; repeatable)",
    )
    p.add_argument("--studies", action="store_true", help="also record snakecpg gait's, landscape's output")
    p.add_argument(
        "--base",
        default="",
        metavar="FLAGS",
        help="flags given to every run and study, the keys unchanged (e.g. --base='--config "
        "configs/ideal-plant.toml' after a change of defaults, against a record made without it)",
    )
    p = sub.add_parser("compare", help="compare two records")
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    args = parser.parse_args(argv)
    if args.what == "record":
        record(args.dir, args.also, args.studies, args.base)
        return 0
    return compare(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
