# Membrane physics under a finger (docs/contract.md#membrane-physics): the default balloon blown up
# as real rubber (specs/membrane.yaml), then pinched between two fingers.  The
# fingers press the membrane itself: they grip the rubber they touch, the gas
# keeps its amount, and the pressure rises as they go in (`povballoon report
# specs/membrane_squash.yaml --balloon red`); as they let go the rubber peels
# off them and the balloon comes back to its unpressed shape.
version: 1
title: 捏氣球
output:
  width: 480
  height: 360
  frames: 60             # 2.5 s at 24 fps: blow up, pinch, hold, let go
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
  - {balloon: red, action: inflate, frames: [1, 24], volume: [1, 3], law: deceleration}
  - {balloon: red, action: squash, frames: [25, 40], depth: [0, 0.4], law: acceleration,
     indenter: {radius: 0.3, direction: [1, 0, -0.7], at: 1.35}, mirror: true}
  # frames 41-44: the fingers hold still at 0.4
  - {balloon: red, action: squash, frames: [45, 60], depth: [0.4, 0], law: deceleration,
     indenter: {radius: 0.3, direction: [1, 0, -0.7], at: 1.35}, mirror: true}
