"""python -m compliant.bench [--quick] [--json FILE] [--markdown FILE] [--only SECTION ...]"""

from __future__ import annotations

import argparse

from . import LONG_SECTIONS, SECTIONS, main


def cli(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m compliant.bench", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="about a minute instead of about five")
    ap.add_argument("--json", metavar="FILE", help="write every figure, the machine and the settings as JSON")
    ap.add_argument("--markdown", metavar="FILE", help="write the summary tables as Markdown (for the docs)")
    ap.add_argument("--only", nargs="+", choices=SECTIONS + LONG_SECTIONS, default=list(SECTIONS), metavar="SECTION",
                    help=f"run only these sections ({', '.join(SECTIONS)}; {', '.join(LONG_SECTIONS)} only when named)")
    a = ap.parse_args(argv)
    return main(a.quick, a.json, a.markdown, a.only)


if __name__ == "__main__":
    raise SystemExit(cli())
