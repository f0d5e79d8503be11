"""Inverse design benchmark (``make bench``): the time to design each target, at its own
(default) resolution, and the outer iterations it took.

The targets are the test targets of ``tests/test_design.py`` (egg, pear, peanut with a
waist, a heart section) at the storyboard's default resolution, and specs/heart_target.yaml;
each is designed at ``--ratio`` 2 the way ``povballoon design`` does it (on a coarse mesh
first, then polished at its own), and its last frame checked the way a render solves it.
Target: at most 10 minutes each on this machine's 2 cores.  Usage: python bench/design.py
[NAME ...]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from povballoon.design.command import run                                   # noqa: E402
from povballoon.errors import PovballoonError                               # noqa: E402
from design_targets import target_text                                     # noqa: E402

TARGET_MINUTES = 10.0


def busy_seconds() -> float:
    with open("/proc/stat") as f:
        fields = [float(v) for v in f.readline().split()[1:]]
    return (sum(fields) - fields[3] - fields[4]) / 100.0


def main(names: list[str]) -> int:
    names = names or ["egg", "pear", "peanut", "heart", "heart_target"]
    print("inverse design at the default resolution (96 x 72; specs/heart_target.yaml at its own), --ratio 2")
    print(f"{'target':<14}{'minutes':>9}{'CPU-min':>9}{'others':>9}{'iterations':>12}{'RMS %':>8}{'max %':>8}  verdict")
    with tempfile.TemporaryDirectory() as folder:
        for name in names:
            if name == "heart_target":
                spec, balloon = ROOT / "specs" / "heart_target.yaml", "heart"
            else:
                spec = Path(folder) / f"{name}.yaml"
                spec.write_text(target_text(name, around=96, along=72), encoding="utf-8")
                balloon = name
            lines: list[str] = []
            start, busy0, cpu0 = time.monotonic(), busy_seconds(), time.process_time()
            try:
                match = run(str(spec), balloon, 2.0, Path(folder) / f"{name}_designed.yaml", report=lines.append)
                result = f"{100 * match.rms:>8.2f}{100 * match.max:>8.2f}"
            except PovballoonError as err:
                result = f"{'-':>8}{'-':>8}  refused: {str(err).split(': ', 2)[-1][:90]}"
            wall, cpu = time.monotonic() - start, time.process_time() - cpu0
            others = max(busy_seconds() - busy0 - cpu, 0.0)
            iterations = sum(1 for line in lines if ": iteration " in line)
            minutes = wall / 60.0
            print(f"{name:<14}{minutes:>9.2f}{cpu / 60:>9.2f}{others / 60:>9.2f}{iterations:>12d}{result}  "
                  f"{'ok' if minutes <= TARGET_MINUTES else 'SLOW'} (target <= {TARGET_MINUTES:g} min)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
