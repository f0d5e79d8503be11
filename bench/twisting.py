"""Twisting benchmark (``make bench``): the CPU to make a modelling balloon, per frame.

Solves every frame of a storyboard of twists (default specs/balloon_dog_twisted.yaml: one
260 blown with a tail left empty, twisted into nine bubbles and locked three times into a
dog; specs/bubble_chain.yaml is the quick one) in order, as a render does, and prints each
frame's CPU seconds by what happens at it (inflating, twisting, winding, locking, turning), the
Newton factorisations and the contact pairs active, then the totals.  ``--keep`` solves through
the user's state cache, as a command does, so a render after it reads the frames instead of
solving them again (docs/make_twisting_still.py).  Usage:
python bench/twisting.py [--keep] [SPEC.yaml]
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.errors import SolveError                                     # noqa: E402
from povballoon.scene.build import FrameBuilder                              # noqa: E402
from povballoon.storyboard import load                                       # noqa: E402
from povballoon.storyboard.actions import BubbleTrack, InflateTrack, LockTrack, progress   # noqa: E402
from povballoon.storyboard.actions.lock import turned                         # noqa: E402


def phase(tracks, frame: int) -> str:
    """What the timeline does at ``frame``: the track that is under way then, by its action (a
    lock's loop turned across after it: turning)."""
    for track in sorted(tracks, key=lambda t: -t.first):
        if track.first <= frame <= track.last:
            if isinstance(track, BubbleTrack):
                return "twisting" if progress(track, frame) < 0.5 else "winding"
            return "locking" if isinstance(track, LockTrack) else "inflating" if isinstance(track, InflateTrack) \
                else track.action
        if isinstance(track, LockTrack) and (turn := turned(track)) and turn[0] <= frame <= turn[1]:
            return "turning"
    return "holding"


def main(argv: list[str]) -> int:
    keep = "--keep" in argv
    argv = [a for a in argv if a != "--keep"]
    spec = Path(argv[0]) if argv else ROOT / "specs" / "balloon_dog_twisted.yaml"
    board = load(spec)
    if keep:
        from povballoon.memo import USER_CACHE_BUDGET, StageCache, Store, user_cache_dir
        from povballoon.render.cache import code_fingerprint
        builder = FrameBuilder(board, StageCache((Store(user_cache_dir() / "states", code_fingerprint(),
                                                        USER_CACHE_BUDGET),)))
    else:
        builder = FrameBuilder(board)
    balloon = next(b for b in board.balloons if b.modelling is not None)
    twisted = builder.twisted(balloon)
    tracks = [t for t in board.tracks_for(balloon.id)]
    print(f"twisting {spec.relative_to(ROOT) if spec.is_relative_to(ROOT) else spec}: balloon '{balloon.id}', "
          f"{twisted.n} vertices ({twisted.R} rings x {twisted.A}), {board.output.frames} frames")
    print(f"{'frame':>6}  {'phase':<10}{'CPU s':>8}{'factor.':>9}{'chambers':>10}{'contacts':>10}")
    by_phase: dict[str, list[float]] = defaultdict(list)
    total = 0.0
    for f in range(1, board.output.frames + 1):
        factor0, cpu0 = twisted.factorisations, time.process_time()
        try:
            frame = builder.twisted_frame(balloon, f)
        except SolveError as err:                  # made up to here: the figures so far
            print(f"{f:>6}  failed after {time.process_time() - cpu0:.1f} CPU-s: {err}")
            break
        cpu = time.process_time() - cpu0
        total += cpu
        name = "settling" if frame.settling else phase(tracks, f)     # under scene.dynamics, put down
        by_phase[name].append(cpu)
        contacts = twisted.active_contacts(frame)
        print(f"{f:>6}  {name:<10}{cpu:>8.2f}{twisted.factorisations - factor0:>9d}{len(frame.gas):>10d}"
              f"{contacts:>10d}", flush=True)
    print("per phase: " + ", ".join(f"{k} {sum(v) / len(v):.2f} CPU-s a frame ({len(v)} frames)"
                                    for k, v in by_phase.items()))
    made = sum(len(v) for v in by_phase.values())
    print(f"total {total:.1f} CPU-s, {total / max(made, 1):.2f} CPU-s a frame ({made} of {board.output.frames} frames made)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
