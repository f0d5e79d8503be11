# The first steps of every balloon animal: a modelling balloon blown from the neck with
# a tail left empty, then twisted into bubbles, each twist sealing its bubble's air; the
# bubbles press on each other at their joints and never pass through (docs/twisting.md).
# A short one (60 cm blown, 5 cm across), 12 points around: quick to make.
version: 1
title: twisting a modelling balloon
output: {width: 480, height: 360, frames: 22, fps: 12, antialias: 0.3}
camera: {location: [0.5, 0.42, -1.1], look_at: [0, 0.27, 0], angle: 36}
lights:
  - {location: [-4, 7, -6], color: [1, 1, 1], intensity: 1.0}
  - {location: [5, 3, -3], color: [0.8, 0.85, 1.0], intensity: 0.4}
background: {color: [0.96, 0.94, 0.9]}
balloons:
  - id: b
    modelling: {length: 0.6, diameter: 0.05}       # held at its neck, at the origin
    resolution: {around: 12}
    physics: {model: gent, shear_modulus: 1.0, thickness: 0.0002, jm: 50}
    thinning: {strength: 0.35}                      # its rubber thins 12-fold blown: pale less
    material: {color: [0.95, 0.55, 0.1], filter: 0.15, phong: 0.9, phong_size: 90, reflection: 0.05}
timeline:
  - {balloon: b, action: inflate, frames: [1, 6], volume: [1, 20]}      # the rest stays a tail
  - {balloon: b, action: bubble, frames: [8, 11], at: 0.06}
  - {balloon: b, action: bubble, frames: [12, 15], at: 0.12}
  - {balloon: b, action: bubble, frames: [16, 19], at: 0.18, turns: 3}
