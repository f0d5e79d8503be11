"""Targets for inverse design (tests/test_design.py, bench/design.py): balloons drawn as
they should look blown up, that the rest shape cannot simply copy.

Each has the neck of specs/membrane.yaml (a thick lip and pinch the hand holds) and a body
whose inflated shape a scaled-down copy does not make (a membrane rounds a copy out):

    egg     taller than wide, blunt below, pointed above
    pear    a big bulb below, a small one above, joined by a soft waist
    peanut  two equal bulbs and a waist between them
    heart   the egg's profile with heart-shaped sections (a notch and a rounded tip)
"""

from __future__ import annotations

import numpy as np

#: (at, radius) of the body's circle sections, then the top pole's at
PROFILES = {
    "egg": [(0.26, 0.2), (0.36, 0.36), (0.5, 0.5), (0.75, 0.63), (1.05, 0.7), (1.45, 0.68), (1.85, 0.56),
            (2.1, 0.4), (2.25, 0.25), 2.34],
    "pear": [(0.26, 0.22), (0.38, 0.45), (0.6, 0.66), (0.9, 0.72), (1.2, 0.62), (1.42, 0.46), (1.62, 0.4),
             (1.85, 0.42), (2.05, 0.37), (2.2, 0.23), 2.27],
    "peanut": [(0.26, 0.2), (0.36, 0.36), (0.55, 0.53), (0.8, 0.58), (1.05, 0.5), (1.25, 0.42), (1.45, 0.5),
               (1.7, 0.58), (1.95, 0.5), (2.15, 0.3), 2.25],
}
PROFILES["heart"] = PROFILES["egg"]
NAMES = ("egg", "pear", "peanut", "heart")


def _points(points: np.ndarray) -> str:
    return "[" + ", ".join(f"[{x:.4f}, {y:.4f}]" for x, y in points) + "]"


def circle(radius: float, n: int = 8) -> np.ndarray:
    t = np.arange(n) * 2 * np.pi / n
    return radius * np.column_stack([np.cos(t), np.sin(t)])


def heart(size: float, half: int = 7, harmonics: int = 5, notch: float = 0.25) -> np.ndarray:
    """A rounded heart of half-width ``size``, its notch at +y: the classic parametric
    heart (16 sin^3 t, 13 cos t - 5 cos 2t - 2 cos 3t - cos 4t) low-passed to
    ``harmonics`` Fourier terms (the notch and the tip round off), its right half sampled
    at ``half`` equal arcs from the notch to the tip and mirrored (2 half points); the
    first point is the one nearest the +x axis, where the circles' first points are, so
    the sweep's columns do not twist.  ``notch``: the share of the notch's depth kept
    (the rest of the way the points sit on the curve's convex hull)."""
    n = 4096
    t = np.arange(n) * 2 * np.pi / n
    z = 16 * np.sin(t) ** 3 + 1j * (13 * np.cos(t) - 5 * np.cos(2 * t) - 2 * np.cos(3 * t) - np.cos(4 * t))
    spectrum = np.fft.fft(z)
    spectrum[np.abs(np.fft.fftfreq(n, 1.0 / n)) > harmonics] = 0
    z = np.fft.ifft(spectrum)
    z -= z.mean()
    right = z[: n // 2 + 1]                                  # notch (t = 0) down the right to the tip
    arc = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(right)))])
    at = np.interp(np.linspace(0.0, arc[-1], half + 1), arc, np.arange(len(right)))
    right = np.interp(at, np.arange(len(right)), right.real) + 1j * np.interp(at, np.arange(len(right)), right.imag)
    ring = np.concatenate([right, -right[-2:0:-1].real + 1j * right[-2:0:-1].imag])
    ring = np.roll(ring, -int(np.argmin(np.abs(np.angle(ring)))))
    ring *= size / np.abs(ring.real).max()
    points = np.column_stack([ring.real, ring.imag])
    if notch < 1.0:                      # the notch only so deep: part of the way to the hull
        from povballoon.design.shape import convex

        points = notch * points + (1.0 - notch) * convex(points)
    return points


def target_text(name: str, around: int = 16, along: int = 20, frames: int = 6) -> str:
    lines = [
        f"# inverse design target '{name}' (tests/design_targets.py)",
        "version: 1",
        f"output: {{width: 64, height: 48, frames: {frames}}}",
        "balloons:",
        f"  - id: {name}",
        f"    resolution: {{around: {around}, along: {along}}}",
        "    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}",
        "    keyframes:",
        f"      - {{at: 0, points: {_points(circle(0.075))}, thickness: 0.04}}",
        f"      - {{at: 0.05, points: {_points(circle(0.045))}, thickness: 0.04}}",
        f"      - {{at: 0.17, points: {_points(circle(0.08))}, thickness: 0.02}}",
    ]
    *body, top = PROFILES[name]
    for at, radius in body:
        points = heart(radius) if name == "heart" and radius > 0.2 else circle(radius)
        lines.append(f"      - {{at: {at}, points: {_points(points)}}}")
    lines.append(f"      - {{at: {top}, pole: true}}")
    return "\n".join(lines) + "\n"


def designed_first_guess(folder, name: str = "egg", ratio: float = 2.0):
    """(target file, designed file) in ``folder``: the target ``name`` (12 x 14, 3 frames) in
    ``folder/targets/``, and beside it a storyboard written as `povballoon design` writes one
    (design/write.py, its header naming the target as the command was given it) whose rest
    shape is the design's first guess, the target shrunk by ratio^(-1/3): not optimised (quick
    to make), so its last frame misses the target by a fair amount."""
    from povballoon.design.shape import RestShape, neck_keyframes, scaled_copy
    from povballoon.design.write import designed_text
    from povballoon.storyboard import load

    (folder / "targets").mkdir()
    target_file = folder / "targets" / f"{name}.yaml"
    text = target_text(name, around=12, along=14, frames=3)
    target_file.write_text(text)
    board = load(target_file)
    balloon = board.balloons[0]
    neck = neck_keyframes(balloon)
    guess = RestShape(balloon, scaled_copy(balloon, ratio ** (-1.0 / 3.0), neck), neck)
    header = [f"Designed by `povballoon design targets/{name}.yaml --balloon {name} --ratio {ratio:g} "
              f"-o {name}_designed.yaml`:",
              f"balloon '{name}' rests as the keyframes below and, blown to {ratio:g} times its rest volume "
              "over all 3 frames,", f"comes out as {name}.yaml draws it."]
    designed = folder / f"{name}_designed.yaml"
    designed.write_text(designed_text(text, board, 0, guess.balloon_at(np.zeros(guess.n_params)).keyframes, ratio,
                                      header))
    return target_file, designed
