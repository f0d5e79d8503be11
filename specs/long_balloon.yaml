# A long balloon (a closed Gent tube, 9.6 radii long) inflated by volume
# (docs/contract.md#membrane-physics, issue 12): after the hard first breath the pressure peaks, a
# bulge forms at the slightly thinner band in the middle, and further gas
# lengthens the bulged part at a nearly constant pressure — the propagating
# bulge Kyriakides & Chang filmed on latex tubes.
# `povballoon report specs/long_balloon.yaml --balloon tube --plot pv.png`
version: 1
title: 長氣球
output:
  width: 480
  height: 360
  frames: 36
  fps: 12
  antialias: 0.3
camera: {location: [0, 1.2, -14], look_at: [0, 1.2, 0], angle: 45}
lights:
  - {location: [-5, 8, -8], color: [1, 1, 1], intensity: 1.1}
  - {location: [6, 2, -4], color: [0.75, 0.8, 1.0], intensity: 0.35}
background:
  color: [0.95, 0.93, 0.88]
balloons:
  - id: tube
    axis: {base: [-4.6, 1.2, 0], direction: [1, 0, 0]}   # lying down; held at its left end
    resolution: {around: 48, along: 120}
    physics: {model: gent, shear_modulus: 1.0, thickness: 0.01, jm: 30}
    keyframes:
      - {at: 0.0, pole: true}
      - {at: 0.4, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 1.2, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 2.0, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 2.4, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]], thickness: 0.0097}   # the seed
      - {at: 2.8, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 3.6, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 4.4, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 4.8, pole: true}
    material: {color: [0.15, 0.45, 0.85], filter: 0.25, phong: 0.9, phong_size: 80, reflection: 0.04}
timeline:
  - {balloon: tube, action: inflate, frames: [1, 36], volume: [1, 12], law: linear}
