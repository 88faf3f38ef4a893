"""The ``cosim`` command line.  Bad input ends with one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .errors import UserError


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file (see `cosim schema`)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set gait.cycle_time=2.5 (repeatable)")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cosim", description="Walking-pattern filter for biped robots driven by slow (SMA) actuators.")
    sub = p.add_subparsers(dest="command", required=True)
    pat = sub.add_parser("pattern", help="generate one walking pattern and its ZMP stability margin")
    _scenario_args(pat)
    pat.add_argument("--xed", type=float, help="hip ahead of the rear ankle as double support starts, m (default: the scenario's)")
    pat.add_argument("--xsd", type=float, help="hip behind the front ankle as double support ends, m (default: the scenario's)")
    pat.add_argument("--out", required=True, type=Path, help="output folder")
    sub.add_parser("schema", help="print the scenario JSON Schema")
    gait = sub.add_parser("gait", help="print the gait parameters measured on the human data")
    gait.add_argument("--json", action="store_true", help="as JSON")
    return p


def _load(args):
    from .scenario import load

    return load(args.scenario, args.overrides)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.command == "pattern":
            from .study import run_pattern

            summary = run_pattern(_load(args), args.out, args.xed, args.xsd)
            verdict = "stable" if summary["stable"] else "UNSTABLE"
            print(f"{verdict}: min ZMP margin {summary['min_margin_m'] * 1000:.2f} mm at "
                  f"t = {summary['min_margin_time_s']:.3f} s; outputs in {args.out}")
            return 0
        if args.command == "schema":
            from .scenario import schema

            print(json.dumps(schema(), indent=2))
            return 0
        if args.command == "gait":
            from .gait import winter_gait

            g = winter_gait()
            if args.json:
                print(json.dumps(g.as_dict(), indent=2))
            else:
                for key, value in vars(g.normalised).items():
                    print(f"{key:28s} {value:.4f}")
            return 0
    except UserError as exc:
        print(f"cosim: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130
    return 1


if __name__ == "__main__":
    sys.exit(main())
