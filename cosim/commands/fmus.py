"""``cosim fmus build | check | info``."""

from __future__ import annotations

import sys


def main(args) -> int:
    if args.fmus_command == "info":
        from ..fmi.bundled import resolve_fmu
        from ..fmi.fmu import describe, open_fmu

        path, _ = resolve_fmu(str(args.fmu), None)  # as a scenario's path: here, else the project's own
        print(describe(open_fmu(path)))
        return 0
    import os
    from pathlib import Path

    from ..fmi.bundled import FMU_DIR, MODELICA_DIR
    from ..fmubuild import build as fmubuild

    if args.fmus_command == "build" and args.source is not None:  # the user's own model
        out = args.fmus or args.source.parent
        for record in fmubuild.build_user_model(args.source, args.model, out):
            print(f"built {out / record['file']} (FMI {record['fmi_version']}, {record['model']})")
        return 0

    args.modelica = args.modelica or MODELICA_DIR
    if args.fmus is None:
        args.fmus = FMU_DIR
        if args.fmus_command == "build" and not os.access(FMU_DIR, os.W_OK):
            # an installed package's folder may be read-only: build into the user's cache instead
            args.fmus = Path.home() / ".cache" / "cosim" / "fmus"
            print(f"{FMU_DIR} is read-only: building into {args.fmus} (name those FMUs by path in a scenario)",
                  file=sys.stderr)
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
