"""Storyboard stage: load + validate a YAML storyboard into typed, immutable objects.

    board = load("specs/puff.yaml")       # raises StoryboardError listing every problem
    schema()                              # JSON Schema (draft 2020-12) for editors
    reference_markdown()                  # key-by-key reference for the README

The keys are declared once, in ``keys.py`` (descriptor types in ``fields.py``);
the model classes below are what every later stage reads.

**The timeline's actions** (fill, puff, inflate, squash, twist, burst, join) are each
one object, declared in one module of ``actions/``: its track, its keys, its editor
colour, what it says at frame f, its warnings and its place in the deformer list.
Adding an action is a module there (and its name in ``actions.ACTIONS``), and — if it
changes the skin — its stage in ``scene/graph.py``: see ``actions/__init__.py`` and
docs/actions.md.
"""

from .keys import reference_markdown, schema
from .load import load, loads
from .model import (Axis, Background, Balloon, BurstTrack, Camera, Decal, FillTrack, Indenter,
                    Keyframe, Law, Light, Material, Node, Output, PuffTrack, Resolution, SquashTrack,
                    Storyboard, TextBackground, Track, TwistTrack, Vec2, Vec3)

__all__ = [
    "load", "loads", "schema", "reference_markdown",
    "Axis", "Background", "Balloon", "BurstTrack", "Camera", "Decal", "FillTrack", "Indenter",
    "Keyframe", "Law", "Light", "Material", "Node", "Output", "PuffTrack", "Resolution",
    "SquashTrack", "Storyboard", "TextBackground", "Track", "TwistTrack", "Vec2", "Vec3",
]
