"""Where the Jinja templates live (no Jinja needed to read them: the render cache
fingerprints them without building the environment)."""

from __future__ import annotations

import importlib.resources
from pathlib import Path


def template_sources() -> dict[str, str]:
    """Every template's text, by file name.

    From a checkout, the project's ``templates/`` folder; installed, the
    ``templates`` folder inside the package (wheel, egg or zip alike: read
    through :mod:`importlib.resources`, never as a directory name).
    """
    checkout = Path(__file__).resolve().parents[2] / "templates"
    if (checkout / "frame.pov.j2").is_file():
        folder = checkout
    else:
        folder = importlib.resources.files("povballoon").joinpath("templates")
    return {entry.name: entry.read_text(encoding="utf-8")
            for entry in sorted(folder.iterdir(), key=lambda e: e.name) if entry.name.endswith(".j2")}
