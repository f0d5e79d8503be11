# The classic balloon dog, made as a balloon artist makes it: one 260 modelling balloon
# (5 cm x 1.5 m blown) pumped with a tail left empty, twisted into nine bubbles (each twist
# seals its bubble's air) and locked three times: the ears, the front legs, the back legs, each
# pair then turned across the body (docs/twisting.md), then put down on the floor, where it
# settles under its weight (its rubber in Pa under dynamics). 10 points around: about 9
# CPU-minutes to make (bench/twisting.py).
version: 1
title: a balloon dog, twisted
output: {width: 480, height: 360, frames: 54, fps: 12, antialias: 0.3}
camera: {location: [-0.55, 0.2, -1.3], look_at: [0.08, -0.12, 0], angle: 36}   # three quarters, the head
lights:
  - {location: [-4, 7, -6], color: [1, 1, 1], intensity: 1.0}
  - {location: [5, 3, -3], color: [0.8, 0.85, 1.0], intensity: 0.4}
background: {color: [0.96, 0.94, 0.9]}
scene: {floor: {height: -0.3}, dynamics: {}}       # put down on it once made, settles on it
balloons:
  - id: dog
    modelling: {length: 1.5, diameter: 0.05}       # a 260, held at its neck
    resolution: {around: 10}
    physics: {model: gent, shear_modulus: 3.0e5, thickness: 0.0004, jm: 50}
    thinning: {strength: 0.35}                      # its rubber thins 12-fold blown: pale less
    material: {color: [0.85, 0.1, 0.12], filter: 0.1, phong: 0.9, phong_size: 90, reflection: 0.05}
timeline:
  - {balloon: dog, action: inflate, frames: [1, 10], volume: [1, 24]}   # the rest stays a tail
  - {balloon: dog, action: bubble, frames: [11, 12], at: 0.08}          # nose
  - {balloon: dog, action: bubble, frames: [13, 14], at: 0.16}          # ear
  - {balloon: dog, action: bubble, frames: [15, 16], at: 0.24}          # ear
  - {balloon: dog, action: lock, frames: [17, 21], joints: [1, 3]}      # the ears
  - {balloon: dog, action: bubble, frames: [22, 23], at: 0.40}          # neck
  - {balloon: dog, action: bubble, frames: [24, 25], at: 0.50}          # front leg
  - {balloon: dog, action: bubble, frames: [26, 27], at: 0.60}          # front leg
  - {balloon: dog, action: lock, frames: [28, 32], joints: [4, 6]}      # the front legs
  - {balloon: dog, action: bubble, frames: [33, 34], at: 0.82}          # body
  - {balloon: dog, action: bubble, frames: [35, 36], at: 0.92}          # back leg
  - {balloon: dog, action: bubble, frames: [37, 38], at: 1.02}          # back leg
  - {balloon: dog, action: lock, frames: [39, 43], joints: [7, 9]}      # the back legs
