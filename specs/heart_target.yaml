# A heart balloon drawn as it should look blown up: a target for inverse design
# (docs/design.md).  Its keyframes are the shape wanted on screen — heart-shaped
# sections along an axis that points at the camera, a rounded notch above and a
# rounded tip below — and its physics is the rubber it would be made of.  Rendered
# as it is, it shows the target itself (no inflate track: the rest shape).
# `povballoon design specs/heart_target.yaml --balloon heart --ratio 2 -o specs/heart_designed.yaml`
# writes specs/heart_designed.yaml, whose last frame is within RMS 0.58% and 2.87% at
# most of this heart's size (32 x 28 mesh; the notch carved deeper at rest, each trial
# blown up through the 12 frames below as the render blows it up); docs/design.md.
version: 1
title: 心形氣球
output:
  width: 480
  height: 360
  frames: 12             # the inflation over 1 s; the membrane solver takes it from rest in steps this long
  fps: 12
  antialias: 0.3
camera: {location: [0, 1.35, -6.5], look_at: [0, 1.3, 0], angle: 30}
lights:
  - {location: [-5, 8, -8], color: [1, 1, 1], intensity: 1.1}
  - {location: [6, 2, -4], color: [0.75, 0.8, 1.0], intensity: 0.35}
background:
  color: [0.95, 0.93, 0.88]
balloons:
  - id: heart
    axis: {base: [0, 1.3, 0.55], direction: [0, 0, -1]}   # the neck behind, the heart facing the camera
    resolution: {around: 32, along: 28}
    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}
    keyframes:             # the neck (as the hand holds it) -> the front; section y runs down the world here
      - {at: 0.00, points: [[0.075, 0], [0, 0.075], [-0.075, 0], [0, -0.075]], thickness: 0.04}   # the rolled lip
      - {at: 0.05, points: [[0.045, 0], [0, 0.045], [-0.045, 0], [0, -0.045]], thickness: 0.04}   # the pinch
      - {at: 0.17, points: [[0.08, 0], [0, 0.08], [-0.08, 0], [0, -0.08]], thickness: 0.02}
      - {at: 0.26, points: [[0.200, 0.000], [0.141, 0.141], [0.000, 0.200], [-0.141, 0.141], [-0.200, 0.000], [-0.141, -0.141], [0.000, -0.200], [0.141, -0.141]]}
      - {at: 0.36, points: [[0.386, 0.024], [0.259, 0.173], [0.125, 0.308], [0.000, 0.455], [-0.125, 0.308], [-0.259, 0.173], [-0.386, 0.024], [-0.420, -0.162], [-0.293, -0.302], [-0.085, -0.311], [0.000, -0.249], [0.085, -0.311], [0.293, -0.302], [0.420, -0.162]]}
      - {at: 0.50, points: [[0.570, 0.035], [0.383, 0.255], [0.185, 0.454], [0.000, 0.671], [-0.185, 0.454], [-0.383, 0.255], [-0.570, 0.035], [-0.620, -0.239], [-0.432, -0.446], [-0.125, -0.460], [0.000, -0.367], [0.125, -0.460], [0.432, -0.446], [0.620, -0.239]]}
      - {at: 0.68, points: [[0.662, 0.041], [0.444, 0.296], [0.215, 0.527], [0.000, 0.779], [-0.215, 0.527], [-0.444, 0.296], [-0.662, 0.041], [-0.720, -0.278], [-0.502, -0.517], [-0.145, -0.534], [0.000, -0.426], [0.145, -0.534], [0.502, -0.517], [0.720, -0.278]]}
      - {at: 0.86, points: [[0.607, 0.038], [0.407, 0.272], [0.197, 0.483], [0.000, 0.714], [-0.197, 0.483], [-0.407, 0.272], [-0.607, 0.038], [-0.660, -0.255], [-0.460, -0.474], [-0.133, -0.489], [0.000, -0.391], [0.133, -0.489], [0.460, -0.474], [0.660, -0.255]]}
      - {at: 1.00, points: [[0.460, 0.029], [0.309, 0.206], [0.149, 0.366], [0.000, 0.541], [-0.149, 0.366], [-0.309, 0.206], [-0.460, 0.029], [-0.500, -0.193], [-0.349, -0.359], [-0.101, -0.371], [0.000, -0.296], [0.101, -0.371], [0.349, -0.359], [0.500, -0.193]]}
      - {at: 1.10, points: [[0.300, 0.000], [0.212, 0.212], [0.000, 0.300], [-0.212, 0.212], [-0.300, 0.000], [-0.212, -0.212], [0.000, -0.300], [0.212, -0.212]]}
      - {at: 1.17, pole: true}
    material: {color: [0.88, 0.05, 0.16], filter: 0.2, phong: 0.9, phong_size: 80, reflection: 0.05}
