# Two balloons joined (issue 12): the classic demonstration of rubber's pressure peak.
# Both balloons have the same rest shape and rubber; the left one is blown to 4 times
# its rest volume, the right one to 9 times -- both past the peak of the pressure
# curve, where a bigger balloon has the LOWER pressure.  At frame 14 the valve of the
# tube between their necks opens: the gas flows from the small one into the big one,
# the small one empties back over its peak towards its rest size, the big one grows,
# until the pressures are equal (the stable shared state; the total volume is kept).
# `povballoon report specs/two_balloons.yaml --balloon small` (and `--balloon big`)
# prints the pressures per frame; `--plot pv.png` draws them on the pressure curve.
# Solving costs about 10 CPU seconds for the 48 frames (32 x 24 meshes): 6 s blowing
# them up from rest, 2 s the flow's table, 2 s the 35 frames of the flow.
# docs/make_two_balloons_still.py draws the README picture.
version: 1
title: 兩個氣球
output:
  width: 480
  height: 300
  frames: 48
  fps: 24
  antialias: 0.3
camera: {location: [0, 3.2, -7.0], look_at: [0.15, 1.0, 0], angle: 40}
lights:
  - {location: [-5, 8, -8], color: [1, 1, 1], intensity: 1.1}
  - {location: [6, 3, -4], color: [0.75, 0.8, 1.0], intensity: 0.35}
background:
  color: [0.95, 0.93, 0.88]
scene:
  floor: {height: 0, material: {color: [0.78, 0.75, 0.7], reflection: 0.04}}
  props:                 # the tube between the necks, its valve and the valve's stand
    - {cylinder: {base: [-0.31, 1.2, 0], cap: [0.31, 1.2, 0], radius: 0.026}, material: {color: [0.92, 0.92, 0.88], filter: 0.5}}
    - {sphere: {center: [0, 1.2, 0], radius: 0.065}, material: &brass {color: [0.78, 0.6, 0.25], phong: 0.6, phong_size: 40, reflection: 0.08}}
    - {cylinder: {base: [0, 1.2, 0], cap: [0, 1.36, 0], radius: 0.016}, material: *brass}
    - {box: {corner1: [-0.1, 1.34, -0.018], corner2: [0.1, 1.38, 0.018]}, material: *brass}
    - {cylinder: {base: [0, 0, 0], cap: [0, 1.14, 0], radius: 0.02}, material: {color: [0.35, 0.33, 0.3]}}
    - {cylinder: {base: [0, 0, 0], cap: [0, 0.02, 0], radius: 0.25}, material: {color: [0.35, 0.33, 0.3]}}
balloons:
  - &balloon
    id: small
    axis: {base: [-0.3, 1.2, 0], direction: [-1, 0, 0]}    # its neck on the tube, lying to the left
    resolution: {around: 32, along: 24}
    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}
    keyframes:             # the default balloon at 0.42 of its size: neck (thick) -> top
      - {at: 0.0, points: [[0.0315, 0], [0, 0.0315], [-0.0315, 0], [0, -0.0315]], thickness: 0.04}   # the rolled lip
      - {at: 0.021, points: [[0.019, 0], [0, 0.019], [-0.019, 0], [0, -0.019]], thickness: 0.04}
      - {at: 0.071, points: [[0.034, 0], [0, 0.034], [-0.034, 0], [0, -0.034]], thickness: 0.02}
      - {at: 0.189, points: [[0.139, 0], [0, 0.139], [-0.139, 0], [0, -0.139]]}
      - {at: 0.399, points: [[0.294, 0], [0, 0.294], [-0.294, 0], [0, -0.294]]}
      - {at: 0.630, points: [[0.336, 0], [0, 0.336], [-0.336, 0], [0, -0.336]]}
      - {at: 0.861, points: [[0.260, 0], [0, 0.260], [-0.260, 0], [0, -0.260]]}
      - {at: 1.008, pole: true}
    material: {color: [0.12, 0.32, 0.85], filter: 0.25, phong: 0.9, phong_size: 80, reflection: 0.04}
  - <<: *balloon
    id: big
    axis: {base: [0.3, 1.2, 0], direction: [1, 0, 0]}      # its neck on the tube, lying to the right
    material: {color: [0.86, 0.06, 0.10], filter: 0.25, phong: 0.9, phong_size: 80, reflection: 0.04}
timeline:
  - {balloon: small, action: inflate, frames: [1, 10], volume: [1, 4], law: deceleration}
  - {balloon: big, action: inflate, frames: [1, 10], volume: [1, 9], law: deceleration}
  - {action: join, balloons: [small, big], frames: [14, 48], conductance: 75}
