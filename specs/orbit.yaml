# A camera move round a balloon being blown up (camera.keys, docs/contract.md#camera-keys).
# The camera circles the balloon once, rising a little, and zooms in as the
# balloon grows; at each key frame it stands exactly at the key, between them
# location, look_at and angle follow C2 splines through the keys.
version: 1
title: orbit
output: {width: 480, height: 360, frames: 48, fps: 24, antialias: 0.3}
camera:
  keys:
    - {frame: 1,  location: [0, 1.4, -9],    look_at: [0, 1.1, 0], angle: 30}
    - {frame: 13, location: [9, 2.0, 0],     look_at: [0, 1.2, 0], angle: 32}
    - {frame: 25, location: [0, 2.6, 9],     look_at: [0, 1.3, 0], angle: 34}
    - {frame: 37, location: [-9, 2.2, 0],    look_at: [0, 1.4, 0], angle: 35}
    - {frame: 48, location: [-0.6, 1.8, -9], look_at: [0, 1.45, 0], angle: 36}
lights:
  - {location: [-5, 8, -8], color: [1, 1, 1], intensity: 1.0}
  - {location: [6, 6, 7], color: [0.8, 0.85, 1.0], intensity: 0.5}
background: {color: [0.95, 0.93, 0.88]}
scene:
  floor: {height: 0.0, material: {color: [0.55, 0.6, 0.5]}}
  props:
    - {box: {corner1: [1.6, 0, -0.3], corner2: [2.2, 0.6, 0.3]}, material: {color: [0.9, 0.75, 0.2]}}
balloons:
  - id: red
    axis: {base: [0, 0.15, 0], direction: [0, 1, 0]}
    resolution: {around: 72, along: 56}
    keyframes:
      - {at: 0.00, points: [[0.075, 0], [0, 0.075], [-0.075, 0], [0, -0.075]], moduli: 60}
      - {at: 0.05, points: [[0.045, 0], [0, 0.045], [-0.045, 0], [0, -0.045]], moduli: 60}
      - {at: 0.17, points: [[0.08, 0], [0, 0.08], [-0.08, 0], [0, -0.08]], moduli: 10}
      - {at: 0.45, points: [[0.33, 0], [0, 0.33], [-0.33, 0], [0, -0.33]], moduli: 5.0}
      - {at: 0.95, points: [[0.70, 0], [0, 0.70], [-0.70, 0], [0, -0.70]], moduli: 3.2}
      - {at: 1.50, points: [[0.80, 0], [0, 0.80], [-0.80, 0], [0, -0.80]], moduli: 2.0}
      - {at: 2.05, points: [[0.62, 0], [0, 0.62], [-0.62, 0], [0, -0.62]], moduli: 1.9}
      - {at: 2.40, pole: true, moduli: 2.0}
    material: {color: [0.86, 0.06, 0.10], filter: 0.25, phong: 0.9, phong_size: 80, reflection: 0.04}
    decal: {text: 生日快樂, color: [1, 0.85, 0.2], u: [0.1, 0.4], v: [0.45, 0.7]}
timeline:
  - {balloon: red, action: fill, frames: [1, 12], law: linear}
  - {balloon: red, action: puff, frames: [13, 48], pressure: [0, 1], law: deceleration}
