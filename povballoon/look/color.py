"""Colour, the one transform: storyboard colours are sRGB (as they look in the
picture); POV-Ray with ``assumed_gamma 1.0``, glTF factors and the blending of
exported skin textures work in linear light (IEC 61966-2-1, both ways)."""

from __future__ import annotations

import numpy as np

__all__ = ["linear_from_srgb", "scene_color", "srgb_from_linear"]

#: decimals of a colour written into a scene (and everything that must match a scene)
SCENE_DECIMALS = 6


def linear_from_srgb(srgb) -> np.ndarray:
    """sRGB (any shape, 0..1) -> linear light, same shape, float64."""
    c = np.asarray(srgb, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def srgb_from_linear(linear) -> np.ndarray:
    """Linear light (any shape; clipped to 0..1) -> sRGB, same shape, float64."""
    c = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)


def scene_color(srgb) -> tuple[float, ...]:
    """A storyboard colour as a scene writes it: linear, rounded to
    :data:`SCENE_DECIMALS` decimals, a tuple of floats (fixed text, so .pov files
    are byte-identical from machine to machine)."""
    return tuple(float(x) for x in np.round(linear_from_srgb(srgb), SCENE_DECIMALS))
