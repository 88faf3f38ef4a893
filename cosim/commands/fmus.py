"""``cosim fmus build | check | info``."""

from __future__ import annotations

import sys


def main(args) -> int:
    if args.fmus_command == "info":
        from ..fmi.fmu import describe, open_fmu

        print(describe(open_fmu(args.fmu)))
        return 0
    from ..fmubuild import build as fmubuild

    if args.fmus_command == "build":
        import time

        start = time.perf_counter()
        manifest = fmubuild.build(args.modelica, args.fmus)
        for record in manifest["fmus"]:
            print(f"built {args.fmus / record['file']} (FMI {record['fmi_version']}, {record['model']})")
        print(f"{len(manifest['fmus'])} FMUs in {time.perf_counter() - start:.1f} s; manifest {args.fmus / fmubuild.MANIFEST}")
        return 0
    problems = fmubuild.check(args.modelica, args.fmus)
    for problem in problems:
        print(f"cosim: stale: {problem}", file=sys.stderr)
    if problems:
        return 1
    print(f"{args.fmus}: every FMU is current with {args.modelica} and the build")
    return 0
