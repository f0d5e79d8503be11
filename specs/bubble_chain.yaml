# The first steps of every balloon animal: one 260 blown from the neck with a tail
# left empty, then twisted into bubbles, each twist sealing its bubble's air; the
# bubbles press on each other at their joints and never pass through (docs/twisting.md).
version: 1
title: twisting a 260
output: {width: 480, height: 360, frames: 34, fps: 12, antialias: 0.3}
camera: {location: [0.9, 0.75, -2.4], look_at: [0, 0.62, 0], angle: 36}
lights:
  - {location: [-4, 7, -6], color: [1, 1, 1], intensity: 1.0}
  - {location: [5, 3, -3], color: [0.8, 0.85, 1.0], intensity: 0.4}
background: {color: [0.96, 0.94, 0.9]}
balloons:
  - id: b
    modelling: {length: 1.5, diameter: 0.05}       # a "260", held at its neck
    axis: {base: [0, 0, 0], direction: [0, 1, 0]}
    resolution: {around: 12}
    physics: {model: gent, shear_modulus: 1.0, thickness: 0.0004, jm: 50}
    material: {color: [0.95, 0.55, 0.1], filter: 0.15, phong: 0.9, phong_size: 90, reflection: 0.05}
timeline:
  - {balloon: b, action: inflate, frames: [1, 12], volume: [1, 30]}    # the rest stays a tail
  - {balloon: b, action: bubble, frames: [14, 17], at: 0.08}
  - {balloon: b, action: bubble, frames: [18, 21], at: 0.16}
  - {balloon: b, action: bubble, frames: [22, 25], at: 0.24}
  - {balloon: b, action: bubble, frames: [26, 29], at: 0.32, turns: 3}
