"""The ``cosim`` command line.  Bad input ends with one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from .errors import UserError


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value}: must be at least 1")
    return value


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file (see `cosim schema`)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set gait.cycle_time=2.5 (repeatable)")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cosim", description="Walking-pattern filter for biped robots driven by slow (SMA) actuators.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"cosim {__version__}")
    p.add_argument("--log-level", choices=("debug", "info", "warning", "error"), default="warning",
                   help="what of cosim's log reaches stderr (default: warning; an FMU's warnings among it)")
    p.add_argument("--fmu-logging", action="store_true",
                   help="the FMUs' own debug messages too (each FMU's debug logging switched on), as DEBUG")
    sub = p.add_subparsers(dest="command", required=True)
    pat = sub.add_parser("pattern", help="generate one walking pattern and its ZMP stability margin")
    _scenario_args(pat)
    pat.add_argument("--xed", type=float, help="hip ahead of the rear ankle as double support starts, m (default: the scenario's)")
    pat.add_argument("--xsd", type=float, help="hip behind the front ankle as double support ends, m (default: the scenario's)")
    pat.add_argument("--out", required=True, type=Path, help="output folder")
    scen = sub.add_parser("scenarios", help="list the shipped scenarios, or copy one out to edit it")
    scen_sub = scen.add_subparsers(dest="action")
    copy = scen_sub.add_parser("copy", help="copy a shipped scenario to a file of your own")
    copy.add_argument("name", help="a shipped scenario's name (see `cosim scenarios`)")
    copy.add_argument("target", type=Path, help="the file to write (refused if it exists)")
    sim = sub.add_parser("simulate", help="simulate one pattern on the PyBullet biped with the actuator FMUs")
    _scenario_args(sim)
    sim.add_argument("--xed", type=float, help="as for pattern")
    sim.add_argument("--xsd", type=float, help="as for pattern")
    sim.add_argument("--mode", choices=("fmu", "ideal"), help="override plant.mode")
    sim.add_argument("--out", required=True, type=Path, help="output folder")
    run = sub.add_parser("run", help="the walking-pattern filter: sweep (xed, xsd), size the actuators, keep the most stable")
    _scenario_args(run)
    run.add_argument("--out", required=True, type=Path, help="output folder")
    run.add_argument("--plant", action="store_true", help="real trajectories from the full co-simulation (slow)")
    run.add_argument("--resume", action="store_true", help="finish an interrupted sweep in --out")
    run.add_argument("--executor", choices=("process", "pool", "serial", "dask"), default="process",
                     help="process: watched worker processes (an FMU crash or hang ends only its candidate); "
                          "pool: a plain process pool; serial: this process; dask: a Dask cluster")
    run.add_argument("--workers", type=int, help="local processes (default: all cores)")
    run.add_argument("--scheduler", help="Dask scheduler address for --executor dask")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    limit = sub.add_parser("speed-limit", help="the shortest cycle time that still has a stable pattern")
    _scenario_args(limit)
    limit.add_argument("--out", required=True, type=Path, help="output folder (the filter's outputs at the limit)")
    limit.add_argument("--workers", type=int, help="local processes (default: all cores)")
    des = sub.add_parser("design", help="search the gait and the actuators for the fastest stable walk (Optuna), "
                                       "confirmed in the full co-simulation")
    _scenario_args(des)
    des.add_argument("--out", required=True, type=Path, help="output folder (the study in DIR/study.db)")
    des.add_argument("--trials", type=_positive_int, help="trials to add (default: the scenario's design.trials)")
    des.add_argument("--timeout", type=float, help="wall seconds after which no new trial starts")
    des.add_argument("--workers", type=_positive_int,
                     help="worker processes, or with --executor dask tasks on the cluster (default: this machine's cores)")
    des.add_argument("--executor", choices=("process", "dask"), default="process",
                     help="process: workers on this machine sharing DIR/study.db; dask: workers as tasks on a Dask "
                          "cluster sharing the study through Optuna's DaskStorage")
    des.add_argument("--scheduler", help="Dask scheduler address for --executor dask")
    des.add_argument("--resume", action="store_true", help="continue the study in --out")
    des.add_argument("--quiet", action="store_true", help="no progress bar")
    bench = sub.add_parser("bench", help="print the co-simulation's speed ratios (lockstep overhead, FMU stepping, real-time factor)")
    bench.add_argument("scenario", nargs="?", default=Path("scenarios/paper.yaml"), type=Path)
    bench.add_argument("--steps", type=_positive_int, default=5000, help="physics steps per measurement (default 5000)")
    fmus = sub.add_parser("fmus", help="build, check or inspect the actuator FMUs")
    fsub = fmus.add_subparsers(dest="fmus_command", required=True)
    for name, text in (("build", "rebuild every FMU in fmus/ from modelica/, or build your own model: "
                                 "cosim fmus build MY.mo [--model Package.Model] [--fmus DIR]"),
                       ("check", "fail if an FMU in fmus/ is stale against modelica/ and the build")):
        f = fsub.add_parser(name, help=text)
        if name == "build":
            f.add_argument("source", nargs="?", type=Path, default=None,
                           help="a Modelica file of your own: build its model (into --fmus, default the file's folder)")
            f.add_argument("--model", default=None,
                           help="the model of SOURCE to build (Package.Model, or Model; default: its only model)")
        f.add_argument("--modelica", type=Path, default=None,
                       help="Modelica sources (default: the project's, in the checkout or the installed package)")
        f.add_argument("--fmus", type=Path, default=None,
                       help="FMU folder (default: the project's; `build` writes to ~/.cache/cosim/fmus if it is read-only)")
    info = fsub.add_parser("info", help="print an FMU's interface")
    info.add_argument("fmu", type=Path)
    sub.add_parser("schema", help="print the scenario JSON Schema")
    gait = sub.add_parser("gait", help="print the gait parameters measured on the human data")
    gait.add_argument("--json", action="store_true", help="as JSON")
    return p


def _load(args, extra: list[str] = ()):
    """The scenario of a command, with its --set overrides and the ``extra`` ones its flags imply."""
    from .scenario import load

    return load(args.scenario, list(args.overrides) + list(extra))


class Terminated(BaseException):
    """SIGTERM, turned into an exception so that every ``finally`` runs (temporary folders, the
    output lock, the workers) before the process ends."""


def _terminate(signum, frame):
    raise Terminated()


def _logging(level: str, fmu_debug: bool) -> None:
    """cosim's log (Python's logging) to stderr: one logger per FMU instance under cosim.fmu."""
    import logging

    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("cosim: %(name)s: %(levelname)s: %(message)s"))
    handler.setLevel(logging.DEBUG if fmu_debug else getattr(logging, level.upper()))  # (a summary may listen lower)
    # an FMU's error ends its run with an error line that carries the FMU's own words: not twice
    handler.addFilter(lambda r: not (r.name.startswith("cosim.fmu.") and r.levelno >= logging.ERROR))
    root = logging.getLogger("cosim")
    root.handlers[:] = [handler]
    root.setLevel(getattr(logging, level.upper()))
    root.propagate = False
    if fmu_debug:
        logging.getLogger("cosim.fmu").setLevel(logging.DEBUG)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    import signal

    _logging(args.log_level, args.fmu_logging)

    signal.signal(signal.SIGTERM, _terminate)
    try:
        if getattr(args, "out", None) is not None:
            from .outputs.files import output_folder

            with output_folder(args.out):
                return _command(args)
        return _command(args)
    except UserError as exc:
        print(f"cosim: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:  # output piped into `head`: end quietly (Python's own flush at exit too)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a disk full, a folder gone, permissions: one line, no traceback
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"cosim: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Terminated) as exc:
        hint = " (finished candidates are saved: run again with --resume)" if args.command == "run" else ""
        print(f"cosim: {'terminated' if isinstance(exc, Terminated) else 'interrupted'}{hint}", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130


def _scenarios(args) -> int:
    """``cosim scenarios``: the shipped scenarios with their first comment line; ``copy``: one of
    them to a file of the user's (its FMU paths name the project's FMUs, found from anywhere)."""
    from .fmi.bundled import shipped_scenarios

    shipped = shipped_scenarios()
    if args.action == "copy":
        if args.name not in shipped:
            raise UserError(f"no shipped scenario '{args.name}' (there are: {', '.join(shipped)})")
        if args.target.exists():
            raise UserError(f"{args.target}: exists already (choose a new file)")
        text = shipped[args.name].read_text()
        # the copy's editor support: the schema line points at the installed schema, not ../cosim/data
        from .scenario import SCHEMA_PATH

        text = re.sub(r"^# yaml-language-server: \$schema=\S+", f"# yaml-language-server: $schema={SCHEMA_PATH.as_uri()}",
                      text, count=1, flags=re.M)
        args.target.write_text(text)
        print(f"{args.target}: a copy of the shipped scenario {args.name}; run it with `cosim run {args.target} --out DIR`")
        return 0
    for name, path in shipped.items():
        about = next((line.lstrip("# ").strip() for line in path.read_text().splitlines()
                      if line.startswith("#") and "schema" not in line), "")
        print(f"{name:12s} {about}")
    return 0


def _command(args) -> int:
    """Run the parsed command; its return value is the exit code."""
    if args.command == "pattern":
        from .commands.pattern import run_pattern
        from .model.verdict import MIN_MARGIN

        summary = run_pattern(_load(args), args.out, args.xed, args.xsd)
        verdict = "stable" if summary["stable"] else "UNSTABLE"
        print(f"{verdict}: min ZMP margin {summary['min_margin_m'] * 1000:.2f} mm at "
              f"t = {summary['min_margin_time_s']:.3f} s (stable from {MIN_MARGIN * 1000:g} mm); outputs in {args.out}")
        return 0
    if args.command == "simulate":
        from .pipeline import simulate_watched

        summary = simulate_watched(_load(args, [f"plant.mode={args.mode}"] if args.mode else []), args.out, args.xed,
                                   args.xsd)["simulation"]
        if summary["status"] in ("fmu_crash", "fmu_timeout"):
            print(f"cosim: {summary['status']}: {summary['reason']}; the trace up to t = {summary['end_time_s']:.3f} s "
                  f"is in {args.out}", file=sys.stderr)
            return 4
        margin = summary["margin_m"]
        margin_text = (f"{margin * 1000:.2f} mm" if margin is not None else "n/a") + \
            (" (stable)" if summary["stable"] else f" (UNSTABLE: {summary['verdict_reason']})"
             if summary["status"] == "ok" else "")
        # an FMU's failure is an error message (stderr); a walk, fallen or not, is a result (stdout)
        # the walk's time ahead of the reason (an FMU's message names the FMU's own time)
        status, _, reason = summary["status"].partition(": ")
        print(f"{status} at t = {summary['end_time_s']:.3f} s ({summary['mode']}, {summary['contact']} contact)"
              + (f": {reason}" if reason else "") + "; "
              f"walked {summary['walked_distance_m']:.3f} of {summary['planned_distance_m']:.3f} m, "
              f"windowed ZMP margin {margin_text}; outputs in {args.out}",
              file=sys.stderr if summary["status"].startswith("fmu error") else sys.stdout)
        return 0 if summary["status"] == "ok" else 4
    if args.command in ("run", "speed-limit"):
        from .commands.run import main as run_main

        return run_main(args, _load)
    if args.command == "design":
        from .commands.design import main as design_main

        return design_main(args, _load)
    if args.command == "bench":
        from .commands.bench import main as bench_main

        bench_main(args.scenario, args.steps)
        return 0
    if args.command == "fmus":
        from .commands.fmus import main as fmus_main

        return fmus_main(args)
    if args.command == "scenarios":
        return _scenarios(args)
    if args.command == "schema":
        from .scenario import schema

        print(json.dumps(schema(), indent=2))
        return 0
    if args.command == "gait":
        from .model.gait import winter_gait

        g = winter_gait()
        if args.json:
            print(json.dumps(g.as_dict(), indent=2))
        else:
            for key, value in vars(g.normalised).items():
                print(f"{key:28s} {value:.4f}")
        return 0
    return 1


if __name__ == "__main__":
    sys.exit(main())
