"""The `compliant` command: selects and overrides, nothing more (design principle 7).

Usage and configuration errors exit with status 2 and a one-line message.
"""

from __future__ import annotations

import argparse
import sys

from .errors import CompliantError, ConfigError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="compliant", description="Compliance control of collaborating robots.")
    sub = p.add_subparsers(dest="cmd", metavar="COMMAND")
    sub.add_parser("experiments", help="list the built-in experiments")
    run = sub.add_parser("run", help="run an experiment in the simulated cell")
    run.add_argument("name")
    run.add_argument("--config")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    run.add_argument("--out")
    run.add_argument("--seed", type=int, default=0)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.cmd is None:
            parser.print_help()
            return 0
        if args.cmd in ("experiments", "run"):
            try:
                from .tasks import cli_commands  # noqa: PLC0415
            except ImportError:
                print(
                    "compliant: the thesis experiments are not built yet in this version; "
                    "available now: the robot models, kinematics and the library API (see README).",
                    file=sys.stderr,
                )
                return 1
            return cli_commands.dispatch(args)
        raise ConfigError(f"unknown command {args.cmd!r}")
    except ConfigError as e:
        print(f"compliant: {e}", file=sys.stderr)
        return 2
    except CompliantError as e:
        print(f"compliant: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
