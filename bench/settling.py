"""Settling probe: one frame of a made modelling balloon settling on the floor under gravity,
step by step (physics/settling.py, docs/twisting.md#settling-under-gravity).

Not part of ``make bench``: a measuring tool for the settling, which a code edit would otherwise
make costly to iterate on (the stage store is salted with the package's source, so an edit
solves the making again).  ``--save`` reads (or solves, through the user's state cache) the
frames of a storyboard under ``scene.dynamics`` up to the frame before the first settling one
and pickles the balloon and that frame to FILE; without it, FILE is read and that settling
frame's steps are run on the current code, printing for each its time step (over h), Newton's
iterations, its largest move (rest spacings), the kinetic energy, each term's energy change
from the frame's start (the weight, the floor, the springs, the contact: J; the bubbles are rigid), the
total's (kinetic included: it must fall, backward Euler's damping) and every joint's turn
(degrees).  Usage:
python bench/settling.py --save FILE SPEC.yaml
python bench/settling.py FILE
"""

from __future__ import annotations

import pickle
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.physics.energies.gravity import Gravity   # noqa: E402
from povballoon.physics.settling import STEP, Floor, FloorFriction, JointSprings   # noqa: E402


def save(path: Path, spec: Path) -> int:
    from povballoon.memo import USER_CACHE_BUDGET, StageCache, Store, user_cache_dir
    from povballoon.render.cache import code_fingerprint
    from povballoon.scene.build import FrameBuilder
    from povballoon.storyboard import load

    board = load(spec)
    builder = FrameBuilder(board, StageCache((Store(user_cache_dir() / "states", code_fingerprint(),
                                                    USER_CACHE_BUDGET),)))
    balloon = next(b for b in board.balloons if b.modelling is not None)
    twisted = builder.twisted(balloon)
    for f in range(2, board.output.frames + 1):
        before = builder.twisted_frame(balloon, f - 1)
        if twisted.settles(f, before):
            path.write_bytes(pickle.dumps((twisted, f, before)))
            print(f"{path}: balloon '{balloon.id}' at frame {f - 1}, its first settling frame {f}")
            return 0
    print(f"{spec}: no frame settles (scene.dynamics and a floor, and a made balloon?)")
    return 1


def probe(path: Path) -> int:
    twisted, f, before = pickle.loads(path.read_bytes())
    start: dict = {}

    def energies(bubbles, x: np.ndarray) -> dict:
        terms = {}
        for term in bubbles.terms:
            terms[{Gravity: "weight", Floor: "floor", FloorFriction: "friction", JointSprings: "springs"}.get(type(term), "contact")] = term.value(x)
        return terms

    def watch(bubbles, a: np.ndarray, x: np.ndarray, dt: float, iterations: int) -> None:
        if not start:
            start.update(energies(bubbles, a), cpu=time.process_time())
        mass = bubbles.inertia * STEP ** 2               # the settling's inertia, m / h^2 a vertex
        v = (x - a) / (dt * STEP)
        kinetic = 0.5 * float(np.sum(mass[:, None] * v * v))
        now = energies(bubbles, x)
        joints = next(t for t in bubbles.terms if isinstance(t, JointSprings))
        move = float(np.max(np.linalg.norm(x - a, axis=1))) / bubbles.length
        print(f"dt {dt:.4f} it {iterations:>2} move {move:8.4f} kinetic {kinetic:.3e} "
              + " ".join(f"{k} {now[k] - start[k]:+.3e}" for k in now)
              + f" total {sum(now.values()) - sum(start[k] for k in now) + kinetic:+.3e}"
              + f" turns {np.round(np.degrees(joints.angles(x)), 1).tolist()}"
              + f" cpu {time.process_time() - start['cpu']:.1f}", flush=True)

    frame = twisted._settle_frame(f, before, watch=watch)
    print(f"frame {f}: {frame.settling[0]} steps, the last moving {frame.settling[1]:.4f} spacings")
    return 0


def main(argv: list[str]) -> int:
    if argv[:1] == ["--save"] and len(argv) == 3:
        return save(Path(argv[1]), Path(argv[2]))
    if len(argv) == 1:
        return probe(Path(argv[0]))
    print(__doc__.rsplit("Usage:", 1)[1].strip())
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
