"""Write docs/cli.md: every command and option of the command line and its exit codes,
rendered from the parser by fuzzyquad.cli.synopsis() (tests/test_cli.py compares)."""

import sys
from pathlib import Path

from fuzzyquad.cli import synopsis


def main(argv=None) -> None:
    out = Path(argv[0]) if argv else Path(__file__).with_suffix(".md")
    out.write_text(synopsis())


if __name__ == "__main__":
    main(sys.argv[1:])
