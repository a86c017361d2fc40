#!/usr/bin/env python3
"""Write the node's parameter table into docs/ros.md from ``ff_planner.online.params.SPECS``
(``markdown_table``; ``test/ros/test_param_table.py`` fails when the two differ).

    .venv/bin/python tools/param_table.py            # rewrite docs/ros.md's table
    .venv/bin/python tools/param_table.py --check    # exit 1 if it is out of date
"""

from __future__ import annotations

import argparse
import re
import sys

from ff_planner.online.params import TABLE_BEGIN, TABLE_END, markdown_table
from ff_planner.paths import repo_root

DOC = repo_root() / "docs" / "ros.md"


def updated(text: str) -> str:
    """``text`` with its generated table (or, the first time, the hand-written table under
    "| parameter | type |") replaced by ``markdown_table()``."""
    table = markdown_table()
    if TABLE_BEGIN in text:
        begin, rest = text.split(TABLE_BEGIN, 1)
        _, end = rest.split(TABLE_END, 1)
        return begin + table + end
    match = re.search(r"^\| parameter \| type \|.*?\n(?:\|.*\n)+", text, re.M)
    if match is None:
        raise SystemExit(f"{DOC}: no parameter table to replace")
    return text[: match.start()] + table + "\n" + text[match.end() :]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only check: exit 1 if docs/ros.md's table is out of date")
    args = ap.parse_args(argv)
    text = DOC.read_text()
    new = updated(text)
    if args.check:
        if new != text:
            print(f"{DOC}: the parameter table is out of date (run tools/param_table.py)", file=sys.stderr)
            return 1
        return 0
    DOC.write_text(new)
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
