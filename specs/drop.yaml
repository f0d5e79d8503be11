# Dynamics (docs/dynamics.md): a balloon blown up in the hand 70 cm above the floor,
# let go, falling, bouncing and settling on the floor.  Lengths are decimetres (`unit: 0.1`);
# the floor is a barrier the skin never passes (it stops a little above it, never in it).
version: 1
title: drop
output: {width: 400, height: 320, frames: 96, fps: 24, antialias: 0.3}
camera: {location: [0, 4.5, -17], look_at: [0, 3.2, 0], angle: 34}
lights:
  - {location: [-6, 14, -10], color: [1, 1, 1], intensity: 1.1}
  - {location: [7, 3, -5], color: [0.75, 0.8, 1.0], intensity: 0.35}
background: {color: [0.93, 0.91, 0.86]}
scene:
  floor: {height: 0, material: {color: [0.55, 0.6, 0.65]}}
  dynamics: {gravity: [0, -9.81, 0], unit: 0.1, air_density: 1.2, air_pressure: 101325}
balloons:
  - id: red
    axis: {base: [0, 5.0, 0], direction: [0, 1, 0]}
    resolution: {around: 16, along: 14}
    physics: {model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.002, density: 950, damping: 0.05,
              drag: 0.47, gas: air}
    keyframes:
      - {at: 0.00, points: [[0.10, 0], [0, 0.10], [-0.10, 0], [0, -0.10]], thickness: 0.006}
      - {at: 0.15, points: [[0.08, 0], [0, 0.08], [-0.08, 0], [0, -0.08]], thickness: 0.004}
      - {at: 0.60, points: [[0.55, 0], [0, 0.55], [-0.55, 0], [0, -0.55]]}
      - {at: 1.30, points: [[0.80, 0], [0, 0.80], [-0.80, 0], [0, -0.80]]}
      - {at: 1.95, points: [[0.55, 0], [0, 0.55], [-0.55, 0], [0, -0.55]]}
      - {at: 2.20, pole: true}
    material: {color: [0.86, 0.06, 0.10], filter: 0.25, phong: 0.9, phong_size: 80, reflection: 0.04}
timeline:
  - {balloon: red, action: inflate, frames: [1, 12], volume: [1, 4], law: deceleration}
  - {balloon: red, action: release, frame: 16}
