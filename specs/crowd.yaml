# Dynamics (docs/dynamics.md): six balloons blown up in mid-air, three layers of two, let go
# together, falling into an open box and coming to rest against each other, its walls and its
# floor.  Each is blown up where the hand holds its neck, so they hang far enough apart that
# none is blown into another (2.7 dm between layers: a balloon is 2.4 dm tall blown up).
# No two skins ever intersect (tests/test_dynamics.py checks a small crowd with an exact
# triangle test).  Lengths are decimetres (`unit: 0.1`).
version: 1
title: crowd
output: {width: 400, height: 320, frames: 60, fps: 24, antialias: 0.3}
camera: {location: [0, 10, -18], look_at: [0, 3.9, 0], angle: 42}
lights:
  - {location: [-6, 14, -10], color: [1, 1, 1], intensity: 1.1}
  - {location: [7, 5, -5], color: [0.75, 0.8, 1.0], intensity: 0.35}
background: {color: [0.93, 0.91, 0.86]}
scene:
  floor: {height: 0, material: {color: [0.62, 0.55, 0.45]}}
  dynamics: {gravity: [0, -9.81, 0], unit: 0.1, air_density: 1.2, air_pressure: 101325}
  props:                   # the box's four walls, 2.5 high, around a 4.4 x 3.2 floor
    - {box: {corner1: [-2.4, 0, -1.8], corner2: [2.4, 2.5, -1.6]}, material: {color: [0.8, 0.7, 0.5]}}
    - {box: {corner1: [-2.4, 0, 1.6], corner2: [2.4, 2.5, 1.8]}, material: {color: [0.8, 0.7, 0.5]}}
    - {box: {corner1: [-2.4, 0, -1.6], corner2: [-2.2, 2.5, 1.6]}, material: {color: [0.8, 0.7, 0.5]}}
    - {box: {corner1: [2.2, 0, -1.6], corner2: [2.4, 2.5, 1.6]}, material: {color: [0.8, 0.7, 0.5]}}
balloons:
  - id: b1
    axis: {base: [-1.00, 1.00, 0.00], direction: [0, 1, 0]}
    resolution: {around: 10, along: 8}
    physics: {model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.002, damping: 0.05}
    keyframes: &shape
      - {at: 0.00, points: [[0.08, 0], [0, 0.08], [-0.08, 0], [0, -0.08]], thickness: 0.006}
      - {at: 0.50, points: [[0.50, 0], [0, 0.50], [-0.50, 0], [0, -0.50]]}
      - {at: 1.05, points: [[0.65, 0], [0, 0.65], [-0.65, 0], [0, -0.65]]}
      - {at: 1.55, points: [[0.45, 0], [0, 0.45], [-0.45, 0], [0, -0.45]]}
      - {at: 1.75, pole: true}
    material: {color: [0.86, 0.06, 0.1], filter: 0.2, phong: 0.9, phong_size: 80}
  - id: b2
    axis: {base: [1.00, 1.00, 0.00], direction: [0, 1, 0]}
    resolution: {around: 10, along: 8}
    physics: {model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.002, damping: 0.05}
    keyframes: *shape
    material: {color: [0.1, 0.45, 0.85], filter: 0.2, phong: 0.9, phong_size: 80}
  - id: b3
    axis: {base: [-1.25, 3.70, 0.25], direction: [0, 1, 0]}
    resolution: {around: 10, along: 8}
    physics: {model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.002, damping: 0.05}
    keyframes: *shape
    material: {color: [0.95, 0.75, 0.1], filter: 0.2, phong: 0.9, phong_size: 80}
  - id: b4
    axis: {base: [0.75, 3.70, -0.25], direction: [0, 1, 0]}
    resolution: {around: 10, along: 8}
    physics: {model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.002, damping: 0.05}
    keyframes: *shape
    material: {color: [0.15, 0.65, 0.3], filter: 0.2, phong: 0.9, phong_size: 80}
  - id: b5
    axis: {base: [-0.70, 6.40, -0.20], direction: [0, 1, 0]}
    resolution: {around: 10, along: 8}
    physics: {model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.002, damping: 0.05}
    keyframes: *shape
    material: {color: [0.6, 0.2, 0.75], filter: 0.2, phong: 0.9, phong_size: 80}
  - id: b6
    axis: {base: [1.25, 6.40, 0.20], direction: [0, 1, 0]}
    resolution: {around: 10, along: 8}
    physics: {model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.002, damping: 0.05}
    keyframes: *shape
    material: {color: [0.95, 0.45, 0.1], filter: 0.2, phong: 0.9, phong_size: 80}
timeline:
  - {balloon: b1, action: inflate, frames: [1, 6], volume: [1, 2.5]}
  - {balloon: b1, action: release, frame: 8}
  - {balloon: b2, action: inflate, frames: [1, 6], volume: [1, 2.5]}
  - {balloon: b2, action: release, frame: 8}
  - {balloon: b3, action: inflate, frames: [1, 6], volume: [1, 2.5]}
  - {balloon: b3, action: release, frame: 8}
  - {balloon: b4, action: inflate, frames: [1, 6], volume: [1, 2.5]}
  - {balloon: b4, action: release, frame: 8}
  - {balloon: b5, action: inflate, frames: [1, 6], volume: [1, 2.5]}
  - {balloon: b5, action: release, frame: 8}
  - {balloon: b6, action: inflate, frames: [1, 6], volume: [1, 2.5]}
  - {balloon: b6, action: release, frame: 8}
