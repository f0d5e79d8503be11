# A balloon sword, as a balloon artist twists one: a 260 pumped with a tail left empty, a pommel
# and a grip twisted at the neck, then the guard: a loop either side (each a bubble folded back
# and locked at its two ends, a short bubble between the two knots), and the rest of the tube is
# the blade (docs/twisting.md); then put down on the floor. 10 points around: about 8 CPU-minutes
# to make (bench/twisting.py specs/sword.yaml).
version: 1
title: a balloon sword, twisted
output: {width: 480, height: 360, frames: 40, fps: 12, antialias: 0.3}
camera: {location: [0.3, 1.1, -1.5], look_at: [0.2, -0.3, 0.05], angle: 44}
lights:
  - {location: [-4, 7, -6], color: [1, 1, 1], intensity: 1.0}
  - {location: [5, 3, -3], color: [0.8, 0.85, 1.0], intensity: 0.4}
background: {color: [0.94, 0.95, 0.97]}
scene: {floor: {height: -0.3}}                       # put down on it once made
balloons:
  - id: sword
    modelling: {length: 1.5, diameter: 0.05}        # a 260, held at its neck
    resolution: {around: 10}
    physics: {model: gent, shear_modulus: 1.0, thickness: 0.0004, jm: 50}
    thinning: {strength: 0.35}                      # its rubber thins 12-fold blown: pale less
    material: {color: [0.95, 0.75, 0.1], filter: 0.1, phong: 0.9, phong_size: 90, reflection: 0.05}
timeline:
  - {balloon: sword, action: inflate, frames: [1, 10], volume: [1, 38]}   # the rest stays a tail
  - {balloon: sword, action: bubble, frames: [11, 12], at: 0.06}          # pommel
  - {balloon: sword, action: bubble, frames: [13, 14], at: 0.18}          # grip
  - {balloon: sword, action: bubble, frames: [15, 16], at: 0.36}          # the guard's first loop
  - {balloon: sword, action: lock, frames: [17, 21], joints: [2, 3]}      # folded back to the grip
  - {balloon: sword, action: bubble, frames: [22, 23], at: 0.465}         # between the two knots
  - {balloon: sword, action: bubble, frames: [24, 25], at: 0.665}         # the guard's second loop
  - {balloon: sword, action: lock, frames: [26, 30], joints: [4, 5]}      # folded back the other way
