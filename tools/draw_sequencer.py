"""Draw the sequencer's transition tables into docs/sequencer.md (`make drawings`).

Each drawing of `deploy_ros.sequencing.transitions.drawings()` (a mermaid diagram and a table)
replaces what stands between its two markers in the doc:

    <!-- drawn by tools/draw_sequencer.py: NAME -->
    ...
    <!-- end of drawing: NAME -->

With --check nothing is written; the exit status is 1 when the doc differs from the tables
(test/behaviour/test_transitions.py checks the same).
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from deploy_ros.sequencing.transitions import drawings

DOC = Path(__file__).resolve().parent.parent / "docs" / "sequencer.md"


def redrawn(text: str) -> str:
    """`text` with every drawing drawn again between its markers; ValueError for a drawing whose
    markers are missing."""
    for name, drawing in drawings().items():
        begin, end = f"<!-- drawn by tools/draw_sequencer.py: {name} -->\n", f"<!-- end of drawing: {name} -->"
        text, found = re.subn(re.escape(begin) + r".*?" + re.escape(end), lambda _: begin + drawing + end, text,
                              flags=re.S)
        if found != 1:
            raise ValueError(f"{DOC}: {found} places marked for the drawing {name!r}, not 1")
    return text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only tell whether the doc is as drawn")
    args = parser.parse_args(argv)
    text = DOC.read_text()
    drawn = redrawn(text)
    if args.check:
        if drawn != text:
            print(f"{DOC} differs from the tables of deploy_ros/sequencing/transitions.py: run make drawings",
                  file=sys.stderr)
        return int(drawn != text)
    DOC.write_text(drawn)
    return 0


if __name__ == "__main__":
    sys.exit(main())
