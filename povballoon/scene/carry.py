"""Solved membranes handed from one frame builder to the next (the editor's drafts).

A membrane balloon's frame f is reached by solving frames 1..f in order
(:mod:`povballoon.physics.balloon`), at ~0.4 s a frame at the default
resolution, so a preview of a late frame costs tens of seconds.  An edit that
does not touch what the membrane is made of nor the gas volumes it was solved
for (a colour, a decal, the camera, a twist or squash track, another balloon,
more frames) would solve exactly the same frames again, so the new builder
takes the old builder's :class:`~povballoon.physics.balloon.BalloonPhysics`
as it is, and goes on solving from where it stopped (its unpressed frames: the
frames a squash's fingers press are pressed anew).

Only an exact match is carried: the same rest skin (every array of the swept
surface equal), the same rest thickness, law and held neck, and for every
frame already solved the same volume ratio.  An edit that changes the volume
from frame k on is not carried from frame k - 1 either: the solver keeps its
last factorisation across frames (modified Newton), so a frame solved on from
another path's factorisation would differ in its last digits from the same
frame solved from scratch, and a frame must stay a pure function of the
storyboard (byte-identical .pov, the render cache).  Continuing the same path
is exact: it is the very sequence of solves a fresh builder makes.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from ..geometry.surface import Surface
from ..physics.balloon import law_of, rest_thickness
from .build import FrameBuilder


def same_surface(a: Surface, b: Surface) -> bool:
    """Every field of the two swept skins equal (arrays element by element)."""
    for f in fields(Surface):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if x is None or y is None or not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


def solved_frames(builder: FrameBuilder) -> dict[str, int]:
    """{balloon id: the last frame its membrane has solved} for the membranes ``builder`` has
    built so far (none is built by asking: for a page that reports progress)."""
    return {b.id: builder._physics[b.id].solved for b in builder.storyboard.balloons if b.id in builder._physics}


def pressing_frames(builder: FrameBuilder) -> dict[str, int]:
    """{balloon id: the frame a finger's press is being solved for}, for the membranes of
    ``builder`` pressing right now (read while the press runs: for the page's progress)."""
    out = {}
    for b in builder.storyboard.balloons:
        physics = builder._physics.get(b.id)
        if physics is not None and physics.pressing is not None:
            out[b.id] = physics.pressing
    return out


def carry_physics(old: FrameBuilder, new: FrameBuilder) -> list[str]:
    """Give ``new`` the solved membranes of ``old`` it would solve again exactly; returns
    the ids of the balloons carried."""
    carried = []
    for balloon in new.storyboard.balloons:
        physics = old._physics.get(balloon.id)
        if balloon.physics is None or physics is None or balloon.id in new._physics:
            continue
        was = old.storyboard.balloon(balloon.id)
        if (was.physics is None or law_of(was.physics) != law_of(balloon.physics)
                or was.keyframes[0].pole != balloon.keyframes[0].pole
                or not same_surface(physics.rest, new.rest_surface(balloon))
                or not np.array_equal(rest_thickness(was), rest_thickness(balloon))):
            continue
        if any(old.state(was, f).volume != new.state(balloon, f).volume for f in range(1, physics.solved + 1)):
            continue
        physics.forget_presses()                 # a squash edit presses it otherwise: pressed anew
        new._physics[balloon.id] = physics
        carried.append(balloon.id)
    return carried
