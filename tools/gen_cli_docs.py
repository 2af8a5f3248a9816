#!/usr/bin/env python3
"""Write docs/cli.md, the command-line reference, from the parser: ``python tools/gen_cli_docs.py``.

The help is formatted 100 columns wide whatever the terminal, so the page is the same
everywhere (a test checks that the committed page is this script's output)."""

from __future__ import annotations

import os
from pathlib import Path

os.environ["COLUMNS"] = "100"

from rc_bullet.cli import reference_markdown

PAGE = Path(__file__).resolve().parents[1] / "docs" / "cli.md"

if __name__ == "__main__":
    PAGE.write_text(reference_markdown())
    print(f"wrote {PAGE}")
