"""Regenerate docs/scenarios.md from the parameter tables: `python docs/make_scenarios_md.py`.

``--check`` exits 1 (writing nothing) when the committed file differs from the generated
text. tests/test_cli.py runs the same comparison.
"""

import sys
from pathlib import Path

from ttpjax.report import scenarios_markdown

TARGET = Path(__file__).with_name("scenarios.md")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = scenarios_markdown()
    if "--check" in argv:
        same = TARGET.exists() and TARGET.read_text() == text
        print(f"{TARGET}: {'up to date' if same else 'OUT OF DATE (run without --check)'}")
        return 0 if same else 1
    TARGET.write_text(text)
    print(f"wrote {TARGET}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
