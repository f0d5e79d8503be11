# A heart-shaped party balloon lying on its side (swept along a horizontal axis, from
# its front to its back), printed 我愛你 facing the camera: the print is centred where
# the skin looks straight at the camera, upright, reading left to right, and it stretches
# with the skin as the heart is blown up.  The heart's points are drawn clockwise.
# Render it with `make render SPEC=specs/heart_print.yaml`; docs/make_heart_print_still.py
# makes the README's still.
version: 1
title: 我愛你
output:
  width: 480
  height: 360
  frames: 24
  fps: 24
  antialias: 0.3
camera: {location: [0.35, 1.5, -5.2], look_at: [0, 1.0, 0], angle: 34}
lights:
  - {location: [-5, 8, -8], color: [1, 1, 1], intensity: 1.1}
  - {location: [6, 2, -4], color: [0.75, 0.8, 1.0], intensity: 0.35}
background:
  color: [0.95, 0.93, 0.88]
balloons:
  - id: heart
    axis: {base: [0, 1.0, -0.42], direction: [0, 0, 1]}      # horizontal, front to back
    resolution: {around: 96, along: 48}
    keyframes:             # the front pole, heart sections (shallower notch toward the poles), the back pole
      - {at: 0.00, pole: true, moduli: 2.0}
      - {at: 0.12, points: [[0.000, 0.341], [0.165, 0.440], [0.385, 0.429], [0.512, 0.248], [0.440, 0.000], [0.248, -0.220], [0.000, -0.468], [-0.248, -0.220], [-0.440, 0.000], [-0.512, 0.248], [-0.385, 0.429], [-0.165, 0.440]], moduli: 2.0}
      - {at: 0.27, points: [[0.000, 0.452], [0.261, 0.696], [0.609, 0.679], [0.809, 0.392], [0.696, 0.000], [0.392, -0.348], [0.000, -0.739], [-0.392, -0.348], [-0.696, 0.000], [-0.809, 0.392], [-0.609, 0.679], [-0.261, 0.696]], moduli: 2.0}
      - {at: 0.42, points: [[0.000, 0.450], [0.300, 0.800], [0.700, 0.780], [0.930, 0.450], [0.800, 0.000], [0.450, -0.400], [0.000, -0.850], [-0.450, -0.400], [-0.800, 0.000], [-0.930, 0.450], [-0.700, 0.780], [-0.300, 0.800]], moduli: 2.0}
      - {at: 0.57, points: [[0.000, 0.452], [0.261, 0.696], [0.609, 0.679], [0.809, 0.392], [0.696, 0.000], [0.392, -0.348], [0.000, -0.739], [-0.392, -0.348], [-0.696, 0.000], [-0.809, 0.392], [-0.609, 0.679], [-0.261, 0.696]], moduli: 2.0}
      - {at: 0.72, points: [[0.000, 0.341], [0.165, 0.440], [0.385, 0.429], [0.512, 0.248], [0.440, 0.000], [0.248, -0.220], [0.000, -0.468], [-0.248, -0.220], [-0.440, 0.000], [-0.512, 0.248], [-0.385, 0.429], [-0.165, 0.440]], moduli: 2.0}
      - {at: 0.84, pole: true, moduli: 2.0}
    material: {color: [0.86, 0.06, 0.10], filter: 0.25, phong: 0.9, phong_size: 80, reflection: 0.04}
    decal: {text: 我愛你, color: [1.0, 0.86, 0.25], facing: camera, size: 0.95}
timeline:
  - {balloon: heart, action: puff, frames: [1, 24], pressure: [0, 0.45], law: deceleration}
