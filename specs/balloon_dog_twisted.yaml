# The classic balloon dog, made as a balloon artist makes it: one 260 modelling balloon
# (5 cm x 1.5 m blown) pumped with a tail left empty, twisted into nine bubbles (each twist
# seals its bubble's air) and locked three times: the ears, the front legs, the back legs
# (docs/twisting.md). 12 points around: about 33 CPU-minutes to make (bench/twisting.py).
version: 1
title: a balloon dog, twisted
output: {width: 480, height: 360, frames: 60, fps: 12, antialias: 0.3}
camera: {location: [0.3, 0.45, -1.6], look_at: [0, 0.35, 0], angle: 36}
lights:
  - {location: [-4, 7, -6], color: [1, 1, 1], intensity: 1.0}
  - {location: [5, 3, -3], color: [0.8, 0.85, 1.0], intensity: 0.4}
background: {color: [0.96, 0.94, 0.9]}
balloons:
  - id: dog
    modelling: {length: 1.5, diameter: 0.05}       # a 260, held at its neck
    resolution: {around: 12}
    physics: {model: gent, shear_modulus: 1.0, thickness: 0.0004, jm: 50}
    material: {color: [0.85, 0.1, 0.12], filter: 0.1, phong: 0.9, phong_size: 90, reflection: 0.05}
timeline:
  - {balloon: dog, action: inflate, frames: [1, 10], volume: [1, 38]}   # the rest stays a tail
  - {balloon: dog, action: bubble, frames: [11, 13], at: 0.07}          # nose
  - {balloon: dog, action: bubble, frames: [14, 16], at: 0.14}          # ear
  - {balloon: dog, action: bubble, frames: [17, 19], at: 0.21}          # ear
  - {balloon: dog, action: lock, frames: [20, 24], joints: [1, 3]}      # the ears
  - {balloon: dog, action: bubble, frames: [25, 27], at: 0.32}          # neck
  - {balloon: dog, action: bubble, frames: [28, 30], at: 0.40}          # front leg
  - {balloon: dog, action: bubble, frames: [31, 33], at: 0.48}          # front leg
  - {balloon: dog, action: lock, frames: [34, 38], joints: [4, 6]}      # the front legs
  - {balloon: dog, action: bubble, frames: [39, 41], at: 0.63}          # body
  - {balloon: dog, action: bubble, frames: [42, 44], at: 0.71}          # back leg
  - {balloon: dog, action: bubble, frames: [45, 47], at: 0.79}          # back leg
  - {balloon: dog, action: lock, frames: [48, 52], joints: [7, 9]}      # the back legs
