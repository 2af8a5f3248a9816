#!/usr/bin/env python3
"""Randomize scenes: ``tools/gen_shelves.py --n N --seed S --out DIR [--task T]``.

Writes N scenes (one URDF per body, a JSON manifest of their specs) and a headless preview PNG
of each into the new directory DIR. The same seed gives byte-identical files. Same as
``rc-bullet scenes``.
"""

import sys

from rc_bullet.cli import main

if __name__ == "__main__":
    sys.exit(main(["scenes", *sys.argv[1:]]))
