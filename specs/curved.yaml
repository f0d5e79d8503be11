# A curved balloon (docs/contract.md#curved-spines): a long balloon swept along a spine that bends
# in space, with a star-shaped middle section drawn in an SVG file; it is blown
# up, twisted about its curved spine and pressed by a finger across the local
# tangent.
version: 1
title: curved
output: {width: 480, height: 360, frames: 36, fps: 12, antialias: 0.3}
camera: {location: [0.4, 1.6, -6.5], look_at: [0.3, 1.2, 0], angle: 38}
lights:
  - {location: [-5, 8, -8], color: [1, 1, 1], intensity: 1.0}
  - {location: [6, 2, -4], color: [0.75, 0.8, 1.0], intensity: 0.4}
background: {color: [0.95, 0.93, 0.88]}
balloons:
  - id: snake
    axis: {points: [[-1.6, 0.4, 0], [-0.6, 1.2, -0.4], [0.5, 0.9, 0.3], [1.5, 1.7, 0.2], [1.9, 2.4, -0.3]]}
    resolution: {around: 64, along: 120}
    keyframes:
      - {at: 0.0, points: [[0.06, 0], [0, 0.06], [-0.06, 0], [0, -0.06]], moduli: 30}
      - {at: 0.3, points: [[0.22, 0], [0, 0.22], [-0.22, 0], [0, -0.22]], moduli: 5}
      - {at: 1.6, svg: sections/star.svg, scale: 0.008, moduli: 4}
      - {at: 2.9, points: [[0.3, 0], [0, 0.26], [-0.3, 0], [0, -0.26]], moduli: 4}
      - {at: 4.0, points: [[0.25, 0], [0, 0.25], [-0.25, 0], [0, -0.25]], moduli: 4}
      - {at: 4.3, pole: true, moduli: 4}
    material: {color: [0.1, 0.65, 0.3], filter: 0.2, phong: 0.9, phong_size: 80}
    decal: {text: 彎, color: [1, 0.9, 0.3], u: [0.2, 0.45], v: [0.55, 0.75]}
timeline:
  - {balloon: snake, action: puff, frames: [1, 12], pressure: [0, 0.3], law: deceleration}
  - {balloon: snake, action: twist, frames: [13, 24], angle: [0, 120], law: linear}
  - {balloon: snake, action: squash, frames: [25, 36], depth: [0, 0.15], law: acceleration,
     indenter: {radius: 0.25, direction: [0, 0, -1], at: 2.9}, mirror: true}
