"""The `uavctl` command line: run, compare, check, view, replay, batch, report, tune, claims, demo.

Exit codes: 0 for a completed command (a crashed flight is a completed run), 2 for bad input (a message
naming the file and the field, no traceback), 1 for anything else that went wrong.

Each command imports what it needs when it runs (MuJoCo, numba, Rerun, matplotlib, pyarrow and Dask take
seconds to import together), so that `uavctl --help` and `uavctl check` answer at once.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uavctl.atomic import OutputDirError, ensure_output_dir
from uavctl.registry import ALTITUDE_ESTIMATORS, ATTITUDE_CONTROLLERS, TRUTH, PluginError, Registry

SCENARIOS_DIR = Path(__file__).resolve().parent.parent / "scenarios"
PAPER_SCENARIOS = (
    "paper_fig5_jamming_hold.yaml",
    "paper_fig7_ekf_vs_complementary.yaml",
    "paper_fig8_pitch_step.yaml",
)


MAX_SEED = 2**63 - 1  # seeds are stored as int64 in the batch summary
# uavctl.lockstep.plan.LOCKSTEP_DEFAULT, for the help texts only (that package loads MuJoCo and numba, and
# `uavctl --help` must answer at once); tests/test_batch_lockstep.py checks that the two agree.
LOCKSTEP_HELP_DEFAULT = 16


class UsageError(ValueError):
    """Bad command-line input (exit code 2)."""


def load_scenario(path: str | Path) -> Any:
    """The scenario in `path`; a sweep file given instead is a ScenarioError that points to `uavctl batch`."""
    from uavctl.scenario import ScenarioError
    from uavctl.scenario import load_scenario as load

    try:
        return load(path)
    except ScenarioError:
        if not _is_sweep(path):
            raise
    raise ScenarioError(f"{path}: a batch sweep file (it has a `scenarios` list), not a scenario; "
                        f"fly it with `uavctl batch {path}`") from None


def _is_sweep(path: str | Path) -> bool:
    from uavctl.safe_yaml import InputError, read_yaml

    try:
        data = read_yaml(path)
    except InputError:
        return False
    return isinstance(data, dict) and "scenarios" in data


def _at_least(option: str, value: int | None, low: int, high: int | None = None) -> None:
    if value is not None and (value < low or (high is not None and value > high)):
        allowed = f"an integer in [{low}, {high}]" if high is not None else f"an integer >= {low}"
        raise UsageError(f"{option} {value}: allowed values are {allowed}")


def _add_lockstep(parser: argparse.ArgumentParser) -> None:
    """--lockstep N / --no-lockstep: every command that flies many runs groups compatible ones by itself."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--lockstep", type=int, default=None, metavar="N",
                       help="fly compatible runs in lockstep groups of at most N, each flight the same bytes as "
                            f"flown alone (default {LOCKSTEP_HELP_DEFAULT}; docs/lockstep.md)")
    group.add_argument("--no-lockstep", action="store_true", help="fly every run on its own (= --lockstep 1)")


def _lockstep(args: argparse.Namespace) -> int:
    """The lockstep group size the options ask for (1: every run on its own)."""
    if args.no_lockstep:
        return 1
    if args.lockstep is None:
        from uavctl.lockstep.plan import LOCKSTEP_DEFAULT

        return LOCKSTEP_DEFAULT
    if args.lockstep < 1:
        raise UsageError(f"--lockstep {args.lockstep}: allowed values are an integer >= 1 (1, or --no-lockstep: "
                         "every run on its own)")
    return args.lockstep


def _name(registry: Registry, extra: Sequence[str] = ()):
    """An argparse type: a registered name of `registry` (or one of `extra`), or module:Class."""

    def parse(text: str) -> str:
        if text not in extra and not registry.known(text):
            raise argparse.ArgumentTypeError(f"{text!r}: allowed values are {registry.allowed(extra)}")
        return text

    return parse


def _csv(registry: Registry, extra: Sequence[str] = ()):
    one = _name(registry, extra)

    def parse(text: str) -> list[str]:
        items = [one(x.strip()) for x in text.split(",") if x.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"{text!r}: allowed values are {registry.allowed(extra)}")
        return items

    return parse


def _default_run_dir(root: Path, name: str, controller: str, estimator: str, seed: int) -> Path:
    return root / f"{name}-{controller}-{estimator}-s{seed}"


def cmd_run(args: argparse.Namespace) -> int:
    _at_least("--seed", args.seed, 0, MAX_SEED)
    scn = load_scenario(args.scenario)
    controller = args.controller or scn.controller.attitude
    estimator = args.estimator or scn.estimator.kind
    seed = scn.seed if args.seed is None else args.seed
    out = (
        Path(args.out) if args.out else _default_run_dir(Path("runs"), scn.name, controller, estimator, seed)
    )
    ensure_output_dir(out, "--out")
    from uavctl.report_table import format_run
    from uavctl.runner import run_to_dir

    result = run_to_dir(
        scn,
        out,
        controller,
        estimator,
        seed,
        recording=not args.no_recording,
        live=args.live or args.live_url is not None,
        scenario_file=str(args.scenario),
        live_url=args.live_url,
    )
    print(format_run(result))
    print(f"wrote {out}/result.json, flight.npz" + ("" if args.no_recording else ", flight.rrd"))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    _at_least("--workers", args.workers, 1)
    _at_least("--seeds", args.seeds, 1, 10000)
    lockstep = _lockstep(args)
    from uavctl.plugins import check_parts

    scn = load_scenario(args.scenario)
    for controller in args.controllers:  # a bad plug-in stops the comparison before anything flies
        for estimator in args.estimators or [scn.estimator.kind]:
            check_parts(scn, controller, estimator)
    out = Path(args.out) if args.out else Path("runs") / f"compare-{scn.name}"
    if args.baseline and args.baseline not in args.controllers:
        raise UsageError(f"compare: --baseline {args.baseline}: allowed values are {', '.join(args.controllers)}")
    ensure_output_dir(out, "--out")
    from uavctl.compare import compare

    table = compare(
        scn, Path(args.scenario), args.controllers, args.estimators, args.seeds, out, workers=args.workers,
        baseline=args.baseline, recording=not args.no_recording, lockstep=lockstep,
    )
    print(table)
    print(f"wrote {out}/compare.csv and compare.json")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from uavctl.scenario import ScenarioError

    failed = 0
    for path in args.scenarios:
        try:
            scn = load_scenario(path)
        except ScenarioError as exc:
            print(exc, file=sys.stderr)
            failed += 1
            continue
        from uavctl.plant import ModelError, load_model

        try:
            load_model(scn.vehicle.model)
        except ModelError as exc:
            print(f"{path}: vehicle.model: {exc}", file=sys.stderr)
            failed += 1
            continue
        from uavctl.plugins import check_parts
        from uavctl.registry import PluginError

        try:  # a plug-in the scenario names is built and takes its dry calls, as `run` does before it flies
            check_parts(scn, scn.controller.attitude, scn.estimator.kind)
        except PluginError as exc:
            print(f"{path}: {exc}", file=sys.stderr)
            failed += 1
            continue
        print(f"{path}: ok ({scn.name}, {scn.duration_s:g} s, {len(scn.interference)} interference events)")
    return 2 if failed else 0


def cmd_view(args: argparse.Namespace) -> int:
    from uavctl.viewer import view

    target = Path(args.target)
    if not target.exists():
        raise UsageError(f"{target}: no such run directory or .rrd file")
    return view(target, web=args.web)


def cmd_replay(args: argparse.Namespace) -> int:
    from uavctl.replay import ReplayError, format_table, run_replay

    log = Path(args.log)
    if not log.is_file():
        raise UsageError(f"{log}: no such log file")
    out = ensure_output_dir(args.out, "--out") if args.out else None
    try:
        result = run_replay(log, out)
    except ReplayError as exc:
        raise UsageError(str(exc)) from None
    print(format_table(result))
    if out is not None:
        print(f"wrote {result.json_path}, {result.rrd_path} and {result.png_path}")
    return 0


def cmd_batch(args: argparse.Namespace) -> int:
    from uavctl.batch import main_batch

    return main_batch(args, _lockstep(args))


def cmd_report(args: argparse.Namespace) -> int:
    root = Path(args.dir)
    if not root.is_dir():
        raise UsageError(f"{root}: no such directory (a batch, compare or demo output folder)")
    ensure_output_dir(root, "DIR")
    from uavctl.report import FIGURES_DIR, build_report

    out = build_report(root)
    figures = sorted((root / FIGURES_DIR).glob("*.png"))
    print(f"wrote {out}" + (f" and {len(figures)} figures in {root / FIGURES_DIR}:" if figures else ""))
    for path in figures:
        print(f"  {path.name}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from uavctl.tuning.run import PARTS, main_tune

    bad = [p for p in args.parts if p not in PARTS]
    if bad:
        raise UsageError(f"tune: unknown part(s) {', '.join(bad)}; allowed are {', '.join(PARTS)}")
    for option in ("samples", "popsize", "maxiter"):
        _at_least(f"--{option}", getattr(args, option), 1, 10000)
    return main_tune(args)


def cmd_claims(args: argparse.Namespace) -> int:
    from uavctl.claims import main_claims

    _at_least("--seeds", args.seeds, 2, 10000)  # 2 for an interval at all, 20 for the documented claims
    _at_least("--workers", args.workers, 1)
    lockstep = _lockstep(args)
    ensure_output_dir(args.out, "--out")
    return main_claims(args, lockstep)


def cmd_demo(args: argparse.Namespace) -> int:
    _at_least("--workers", args.workers, 1)
    _at_least("--seeds", args.seeds, 1, 10000)
    lockstep = _lockstep(args)
    out_root = ensure_output_dir(args.out, "--out")
    from uavctl.compare import compare

    for name in PAPER_SCENARIOS:
        path = SCENARIOS_DIR / name
        scn = load_scenario(path)
        estimators = list(ALTITUDE_ESTIMATORS.builtins()) if "fig5" in name or "fig7" in name else ["ekf"]
        print(f"\n== {scn.name}: {scn.description.strip().splitlines()[0] if scn.description else ''}")
        print(
            compare(
                scn, path, ["pid", "adrc"], estimators, args.seeds, out_root / scn.name, workers=args.workers,
                lockstep=lockstep,
            )
        )
    from uavctl.report import build_report

    report = build_report(out_root)
    print(f"\nRuns are in {out_root}/ and the paper's figures in {report}; open a run with")
    print(f"`uavctl view {out_root}/<scenario>/<run>`.")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="uavctl", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="fly one scenario and write its run directory")
    r.add_argument("scenario", help="scenario YAML file")
    r.add_argument("--controller", type=_name(ATTITUDE_CONTROLLERS), help="a registered name or module:Class")
    r.add_argument("--estimator", type=_name(ALTITUDE_ESTIMATORS, (TRUTH,)), help="a registered name, truth, "
                   "or module:Class")
    r.add_argument("--seed", type=int)
    r.add_argument("--out", help="run directory (default runs/<scenario>-<controller>-<estimator>-s<seed>)")
    r.add_argument("--no-recording", action="store_true", help="skip the Rerun recording")
    r.add_argument("--live", action="store_true", help="stream the flight to a new Rerun viewer as it runs")
    r.add_argument("--live-url", help="stream to a running viewer instead, e.g. rerun+http://127.0.0.1:9876/proxy")
    r.set_defaults(func=cmd_run)

    c = sub.add_parser("compare", help="fly a scenario with several controllers/estimators over seeds")
    c.add_argument("scenario")
    c.add_argument("--controllers", "--controller", type=_csv(ATTITUDE_CONTROLLERS), default=["pid", "adrc"],
                   help="comma-separated registered names or module:Class")
    c.add_argument("--estimators", "--estimator", type=_csv(ALTITUDE_ESTIMATORS, (TRUTH,)), default=None,
                   help="default: the scenario's")
    c.add_argument("--seeds", type=int, default=3, help="number of seeds (scenario seed, +1, ...)")
    c.add_argument("--workers", type=int, default=1)
    c.add_argument("--baseline", help="controller the others are compared with, paired by seed (default: the first)")
    c.add_argument("--no-recording", action="store_true", help="skip the Rerun recordings")
    c.add_argument("--out")
    _add_lockstep(c)
    c.set_defaults(func=cmd_compare)

    k = sub.add_parser("check", help="validate scenario files")
    k.add_argument("scenarios", nargs="+")
    k.set_defaults(func=cmd_check)

    v = sub.add_parser("view", help="open a run (or .rrd) in the Rerun viewer")
    v.add_argument("target")
    v.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1")
    v.set_defaults(func=cmd_view)

    rp = sub.add_parser("replay", help="run the altitude estimators on a real PX4 ULog")
    rp.add_argument("log")
    rp.add_argument("--out")
    rp.set_defaults(func=cmd_replay)

    b = sub.add_parser("batch", help="run a sweep (scenarios x controllers x seeds x overrides)")
    b.add_argument("spec", nargs="+", help="a sweep YAML, or scenario files")
    b.add_argument("--workers", type=int, default=None)
    b.add_argument("--scheduler", help="tcp://HOST:PORT of a running Dask scheduler")
    b.add_argument("--out", default="runs/batch")
    b.add_argument("--seeds", type=int, default=None)
    b.add_argument("--run-timeout", type=float, default=None,
                   help="seconds per run before it is abandoned (a lockstep group: the sum of its runs')")
    b.add_argument("--no-recording", action="store_true")
    b.add_argument("--quiet", action="store_true")
    _add_lockstep(b)
    b.add_argument("--lockstep-threads", type=int, default=1, metavar="T",
                   help="MuJoCo threads per lockstep group (default 1: the workers share the cores)")
    b.set_defaults(func=cmd_batch)

    rep = sub.add_parser("report", help="figures and tables from a finished batch or compare directory")
    rep.add_argument("dir")
    rep.set_defaults(func=cmd_report)

    t = sub.add_parser("tune", help="tune the controllers (tuned_gains.yaml) or sample the Pareto fronts")
    t.add_argument("parts", nargs="*", help="of pid, adrc, ladrc, height, position (default: pid adrc ladrc)")
    t.add_argument("--front", action="store_true", help="sample the fronts into docs/ (CSV and figure)")
    t.add_argument("--samples", type=int, default=32, help="Sobol samples per controller, rise time and box")
    t.add_argument("--popsize", type=int, default=6, help="differential evolution: population per parameter")
    t.add_argument("--maxiter", type=int, default=20, help="differential evolution: generations")
    t.add_argument("--seed", type=int, default=12)
    t.add_argument("--no-calibrate", action="store_true", help="skip the MuJoCo rise-time calibration")
    t.set_defaults(func=cmd_tune)

    cl = sub.add_parser("claims", help="fly the paper's claims on paired seeds; write docs/claims.md, README table")
    cl.add_argument("--seeds", type=int, default=20)
    cl.add_argument("--workers", type=int, default=2)
    cl.add_argument("--out", default="runs/claims")
    _add_lockstep(cl)
    cl.set_defaults(func=cmd_claims)

    d = sub.add_parser("demo", help="fly the paper's scenarios with PID and ADRC and print the comparison")
    d.add_argument("--out", default="runs/demo")
    d.add_argument("--seeds", type=int, default=2)
    d.add_argument("--workers", type=int, default=2)
    _add_lockstep(d)
    d.set_defaults(func=cmd_demo)
    return p


def _bad_input() -> tuple[type[BaseException], ...]:
    """The exceptions that mean bad input (exit 2). A module's error class is looked up only if the
    module was loaded: an exception of a module never imported cannot have been raised."""
    found: list[type[BaseException]] = [UsageError, OutputDirError, ConnectionError, FileNotFoundError, PluginError]
    for module, name in (("uavctl.scenario", "ScenarioError"), ("uavctl.plant", "ModelError")):
        if module in sys.modules:
            found.append(getattr(sys.modules[module], name))
    return tuple(found)


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    """Warnings as one line, `uavctl: warning: ...`, without the source line they were raised from."""
    print(f"uavctl: warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return args.func(args)
    except _bad_input() as exc:
        print(f"uavctl: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # outputs that cannot be written (a full disk): a message, not a traceback
        print(f"uavctl: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("uavctl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
