"""Independent balloons' membrane chains solved in processes (scene/parallel.py): the frames
are byte-identical to a serial solve's, and the parallel pass is what solved them."""

from __future__ import annotations

import numpy as np

from povballoon.scene import parallel
from povballoon.storyboard import loads
from povballoon.workspace import Workspace

TWO = """\
version: 1
output: {width: 48, height: 36, frames: 4, fps: 4}
camera: {location: [0, 0, -7], look_at: [0, 0, 0], angle: 40}
balloons:
  - id: left
    axis: {base: [-1.3, -1, 0], direction: [0, 1, 0]}
    resolution: {around: 24, along: 16}
    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}
    keyframes:
      - {at: 0.0, pole: true}
      - {at: 1.0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}
      - {at: 2.0, pole: true}
  - id: right
    axis: {base: [1.3, -1, 0], direction: [0, 1, 0]}
    resolution: {around: 24, along: 16}
    physics: {model: mooney-rivlin, shear_modulus: 1.5, alpha: 0.1, thickness: 0.012}
    keyframes:
      - {at: 0.0, pole: true}
      - {at: 0.8, points: [[0.8, 0], [0, 0.9], [-0.8, 0], [0, -0.9]]}
      - {at: 1.9, pole: true}
  - id: plain
    axis: {base: [0, 1.2, 0], direction: [0, 1, 0]}
    resolution: {around: 16, along: 10}
    keyframes:
      - {at: 0.0, pole: true}
      - {at: 0.5, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 1.0, pole: true}
timeline:
  - {balloon: left, action: inflate, frames: [1, 4], volume: [1, 2.5]}
  - {balloon: right, action: inflate, frames: [1, 4], volume: [1, 1.8]}
"""


def _frames(tmp_path, name: str, workers: int) -> tuple[list[bytes], Workspace]:
    ws = Workspace(out_dir=tmp_path / name)
    ws.use(loads(TWO))
    ws.rehearse([1, 2, 3, 4], workers=workers)
    paths = ws.compile([1, 2, 3, 4])
    return [p.read_bytes() for p in paths], ws


def test_independent_chains_solved_in_processes_give_the_serial_frames(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache-serial"))
    serial, ws_serial = _frames(tmp_path, "serial", workers=1)
    assert ws_serial.cache.made["equilibria"] == 8              # 2 balloons x frames 1-4

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache-parallel"))
    side_by_side, ws_parallel = _frames(tmp_path, "parallel", workers=2)
    assert ws_parallel.cache.made["equilibria"] == 0            # the processes solved every frame
    assert side_by_side == serial                               # byte-identical .pov text
    for balloon in ws_serial.storyboard.balloons[:2]:
        a = ws_serial.builder.equilibrium(balloon, 4)
        b = ws_parallel.builder.equilibrium(balloon, 4)
        assert np.array_equal(a.x, b.x) and a.pressure == b.pressure


def test_joined_balloons_are_one_group():
    """A join's flow reads both balloons' states: their chains are solved in one process."""
    assert parallel.groups(loads(TWO)) == [("left",), ("right",)]
    joined = TWO.replace("frames: [1, 4], volume: [1, 2.5]", "frames: [1, 2], volume: [1, 2.5]").replace(
        "frames: [1, 4], volume: [1, 1.8]", "frames: [1, 2], volume: [1, 1.8]")
    joined += "  - {action: join, balloons: [left, right], frames: [3, 4], conductance: 50}\n"
    assert parallel.groups(loads(joined)) == [("left", "right")]
