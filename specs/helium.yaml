# Dynamics (docs/dynamics.md): a helium balloon blown up in the hand, let go, caught
# by its string and swaying above the anchor.  Lengths are decimetres (`unit: 0.1`), the
# rubber's modulus is in Pa; the gas is sealed at the release and follows p V^1.66 from then.
# `povballoon report specs/helium.yaml --balloon he` prints its centroid and speed per frame.
version: 1
title: helium
output: {width: 320, height: 400, frames: 96, fps: 24, antialias: 0.3}
camera: {location: [0, 4.2, -16], look_at: [0, 3.6, 0], angle: 34}
lights:
  - {location: [-6, 12, -10], color: [1, 1, 1], intensity: 1.1}
  - {location: [7, 3, -5], color: [0.75, 0.8, 1.0], intensity: 0.35}
background: {color: [0.80, 0.88, 0.97]}
scene:
  floor: {height: 0}
  dynamics: {gravity: [0, -9.81, 0], unit: 0.1, air_density: 1.2, air_pressure: 101325}
balloons:
  - id: he
    axis: {base: [0, 1.0, 0], direction: [0, 1, 0]}
    resolution: {around: 16, along: 14}
    physics: {model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.001, density: 950, damping: 0.05,
              drag: 0.47, gas: helium}
    keyframes:
      - {at: 0.00, points: [[0.10, 0], [0, 0.10], [-0.10, 0], [0, -0.10]], thickness: 0.004}
      - {at: 0.15, points: [[0.08, 0], [0, 0.08], [-0.08, 0], [0, -0.08]], thickness: 0.003}
      - {at: 0.60, points: [[0.55, 0], [0, 0.55], [-0.55, 0], [0, -0.55]]}
      - {at: 1.30, points: [[0.80, 0], [0, 0.80], [-0.80, 0], [0, -0.80]]}
      - {at: 1.95, points: [[0.55, 0], [0, 0.55], [-0.55, 0], [0, -0.55]]}
      - {at: 2.20, pole: true}
    material: {color: [0.95, 0.75, 0.10], filter: 0.2, phong: 0.9, phong_size: 80, reflection: 0.04}
timeline:
  - {balloon: he, action: inflate, frames: [1, 18], volume: [1, 6], law: deceleration}
  - {balloon: he, action: release, frame: 24}
  - {balloon: he, action: tether, frames: [1, 96], anchor: [0.8, 0, 0], length: 2.4}
