"""``shimmy-fmu build``: a model declaration as an FMU (FMI 2.0 or 3.0, co-simulation or model exchange; :func:`shimmy_fmu.fmu_build.build_fmu`)."""

from __future__ import annotations

from . import common as C


def cmd_build(args) -> int:
    from shimmy_fmu.fmu_build import build_fmu
    r = build_fmu(C.model(args.model), C.assignments(args.p, "parameter"), kind=args.kind, out_dir=args.out,
                  runtime=args.runtime, fmi_version=args.fmi_version, interface=args.interface)
    d = r.to_dict()
    C.emit(args, d, str(d["fmu"]))
    return 0


def add_parsers(sub) -> None:
    """Register this module's subcommands on the CLI's subparsers."""
    p = sub.add_parser("build", help="build an FMU (FMI 2.0 or 3.0; co-simulation or model exchange)")
    C.add_common(p)
    # no argparse choices: the kinds and which model has which are fmu_build.ports' (checked by build_fmu
    # before anything is written)
    p.add_argument("--kind", default="towed-wheel", metavar="KIND",
                   help="towed-wheel (default; every model), tyre (creep-tyre, delay-tyre, schlippe-dietrich, "
                        "string-tyre) "
                        "or generic (any single-mode ODE declaration without functionals)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--runtime", default="pythonfmu", choices=("pythonfmu", "native"),
                   help="pythonfmu (default; the reference implementation, runs in a Python host) or native "
                        "(one C library, no Python: any FMI host, sources/ and win64 binaries)")
    p.add_argument("--fmi-version", default=2, type=int, choices=(2, 3), dest="fmi_version",
                   help="2 (default: FMI 2.0 co-simulation) or 3 (FMI 3.0 co-simulation; --runtime native only)")
    # no argparse choices: build_fmu names the value, what is allowed, and for a model without Model
    # Exchange (the delay tyre's exact memory) which model to use instead
    p.add_argument("--interface", default="cs", metavar="cs|me",
                   help="cs (default: co-simulation, the FMU integrates) or me (FMI 2.0 Model Exchange, the host "
                        "integrates; --runtime native; creep-tyre, rigid-wheel, delay-tyre-mol)")
    p.set_defaults(func=cmd_build)
