"""The ``bevstruct`` command line."""
from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    from . import __version__  # imports the extension

    parser = argparse.ArgumentParser(prog="bevstruct", description=__doc__)
    parser.add_argument("--version", action="version", version=f"bevstruct {__version__}")
    sub = parser.add_subparsers(dest="command")
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
