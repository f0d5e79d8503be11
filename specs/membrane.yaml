# Membrane physics (docs/contract.md#membrane-physics): the default red balloon as real rubber.
# Its swept shape is the stress-free rest shape; an inflate track pushes gas in
# (the enclosed volume, times the rest volume) and the pressure comes out of the
# equilibrium of a neo-Hookean skin.  The neck is four times thicker than the
# body, so the body gives first, and the pressure passes its peak on the way.
# `povballoon report specs/membrane.yaml --balloon red` prints it per frame.
version: 1
title: 橡膠氣球
output:
  width: 480
  height: 360
  frames: 48
  fps: 24
  antialias: 0.3
camera: {location: [0, 1.5, -9], look_at: [0, 1.45, 0], angle: 34}
lights:
  - {location: [-5, 8, -8], color: [1, 1, 1], intensity: 1.1}
  - {location: [6, 2, -4], color: [0.75, 0.8, 1.0], intensity: 0.35}
background:
  color: [0.95, 0.93, 0.88]
balloons:
  - id: red
    axis: {base: [0, 0.15, 0], direction: [0, 1, 0]}
    resolution: {around: 96, along: 72}
    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}
    keyframes:             # base (the neck) → top; the neck is thick, the body thin
      - {at: 0.00, points: [[0.075, 0], [0, 0.075], [-0.075, 0], [0, -0.075]], thickness: 0.04}   # the rolled lip
      - {at: 0.05, points: [[0.045, 0], [0, 0.045], [-0.045, 0], [0, -0.045]], thickness: 0.04}   # the pinch
      - {at: 0.17, points: [[0.08, 0], [0, 0.08], [-0.08, 0], [0, -0.08]], thickness: 0.02}
      - {at: 0.45, points: [[0.33, 0], [0, 0.33], [-0.33, 0], [0, -0.33]]}
      - {at: 0.95, points: [[0.70, 0], [0, 0.70], [-0.70, 0], [0, -0.70]]}
      - {at: 1.50, points: [[0.80, 0], [0, 0.80], [-0.80, 0], [0, -0.80]]}
      - {at: 2.05, points: [[0.62, 0], [0, 0.62], [-0.62, 0], [0, -0.62]]}
      - {at: 2.40, pole: true}
    material: {color: [0.86, 0.06, 0.10], filter: 0.25, phong: 0.9, phong_size: 80, reflection: 0.04}
timeline:
  - {balloon: red, action: inflate, frames: [1, 48], volume: [1, 3], law: deceleration}
