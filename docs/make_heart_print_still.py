"""The README's print still: specs/heart_print.yaml, a heart-shaped balloon lying on its
side with 我愛你 printed facing the camera, at rest (frame 1) and blown up (frame 24).

    .venv/bin/python docs/make_heart_print_still.py

Work files go to out/heart_print_still/; the picture to docs/heart_print.png.
"""

from __future__ import annotations

import sys

from make_membrane_squash_still import still_row


def main() -> int:
    return still_row("specs/heart_print.yaml", (1, 24), "heart_print_still", "heart_print.png")


if __name__ == "__main__":
    sys.exit(main())
