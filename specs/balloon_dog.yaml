# A balloon dog: nine modelling balloons on curved spines, each squeezed nearly
# shut at its joints by `pinch` keyframes, so the sections between become lobes
# (`pinch` in docs/reference.md; the keyframes were laid out by lobe: pinch, shoulder,
# body, shoulder, pinch).
# The dog is blown up a little more (the stiff pinches stay shut while the lobes fill).
version: 1
title: balloon dog
output: {width: 480, height: 360, frames: 24, fps: 12, antialias: 0.3}
camera: {location: [1.3, 2.1, -4.8], look_at: [0.3, 1.12, 0], angle: 38}
lights:
  - {location: [-4, 7, -6], color: [1, 1, 1], intensity: 1.0}
  - {location: [5, 3, -3], color: [0.8, 0.85, 1.0], intensity: 0.4}
background: {color: [0.96, 0.94, 0.9]}
scene:
  floor: {height: 0.0, material: {color: [0.9, 0.88, 0.84]}}
balloons:
  - id: body
    axis: {points: [[0.55, 1.0, 0.0], [0.0, 1.04, 0.0], [-0.55, 1.0, 0.0]]}   # arc length 1.104
    resolution: {around: 40, along: 99}
    keyframes:
      - {at: 0.000, pinch: 0.014, moduli: 20}
      - {at: 0.035, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.130, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.972, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 1.067, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 1.102, pinch: 0.014, moduli: 20}
    material: &rubber {color: [0.15, 0.45, 0.95], filter: 0.15, phong: 0.9, phong_size: 90, reflection: 0.05}
  - id: neck_head
    axis: {points: [[0.56, 1.0, 0.0], [0.68, 1.3, 0.0], [0.82, 1.58, 0.0], [1.05, 1.66, 0.0], [1.32, 1.6, 0.0]]}   # arc length 1.172
    resolution: {around: 40, along: 105}
    keyframes:
      - {at: 0.000, pinch: 0.014, moduli: 20}
      - {at: 0.035, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.130, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.490, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.585, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.620, pinch: 0.014, moduli: 20}
      - {at: 0.655, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.750, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.982, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 1.092, points: [[0.089, 0], [0, 0.089], [-0.089, 0], [0, -0.089]]}
      - {at: 1.152, pole: true}
    material: *rubber
  - id: ear_l
    axis: {points: [[0.86, 1.68, -0.08], [0.78, 1.9, -0.16], [0.62, 2.0, -0.19]]}   # arc length 0.446
    resolution: {around: 40, along: 40}
    keyframes:
      - {at: 0.000, pinch: 0.014, moduli: 20}
      - {at: 0.035, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.116, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.270, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.366, points: [[0.089, 0], [0, 0.089], [-0.089, 0], [0, -0.089]]}
      - {at: 0.426, pole: true}
    material: *rubber
  - id: ear_r
    axis: {points: [[0.86, 1.68, 0.08], [0.78, 1.9, 0.16], [0.62, 2.0, 0.19]]}   # arc length 0.446
    resolution: {around: 40, along: 40}
    keyframes:
      - {at: 0.000, pinch: 0.014, moduli: 20}
      - {at: 0.035, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.116, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.270, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.366, points: [[0.089, 0], [0, 0.089], [-0.089, 0], [0, -0.089]]}
      - {at: 0.426, pole: true}
    material: *rubber
  - id: leg_fl
    axis: {points: [[0.55, 0.98, -0.02], [0.56, 0.5, -0.14], [0.58, 0.1, -0.18]]}   # arc length 0.898
    resolution: {around: 40, along: 80}
    keyframes:
      - {at: 0.000, pinch: 0.014, moduli: 20}
      - {at: 0.035, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.130, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.708, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.818, points: [[0.089, 0], [0, 0.089], [-0.089, 0], [0, -0.089]]}
      - {at: 0.878, pole: true}
    material: *rubber
  - id: leg_fr
    axis: {points: [[0.55, 0.98, 0.02], [0.56, 0.5, 0.14], [0.58, 0.1, 0.18]]}   # arc length 0.898
    resolution: {around: 40, along: 80}
    keyframes:
      - {at: 0.000, pinch: 0.014, moduli: 20}
      - {at: 0.035, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.130, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.708, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.818, points: [[0.089, 0], [0, 0.089], [-0.089, 0], [0, -0.089]]}
      - {at: 0.878, pole: true}
    material: *rubber
  - id: leg_bl
    axis: {points: [[-0.55, 0.98, -0.02], [-0.56, 0.5, -0.14], [-0.58, 0.1, -0.18]]}   # arc length 0.898
    resolution: {around: 40, along: 80}
    keyframes:
      - {at: 0.000, pinch: 0.014, moduli: 20}
      - {at: 0.035, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.130, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.708, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.818, points: [[0.089, 0], [0, 0.089], [-0.089, 0], [0, -0.089]]}
      - {at: 0.878, pole: true}
    material: *rubber
  - id: leg_br
    axis: {points: [[-0.55, 0.98, 0.02], [-0.56, 0.5, 0.14], [-0.58, 0.1, 0.18]]}   # arc length 0.898
    resolution: {around: 40, along: 80}
    keyframes:
      - {at: 0.000, pinch: 0.014, moduli: 20}
      - {at: 0.035, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.130, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.708, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.818, points: [[0.089, 0], [0, 0.089], [-0.089, 0], [0, -0.089]]}
      - {at: 0.878, pole: true}
    material: *rubber
  - id: tail
    axis: {points: [[-0.56, 1.0, 0.0], [-0.74, 1.25, 0.0], [-0.82, 1.55, 0.0]]}   # arc length 0.622
    resolution: {around: 40, along: 55}
    keyframes:
      - {at: 0.000, pinch: 0.014, moduli: 20}
      - {at: 0.035, points: [[0.065, 0], [0, 0.065], [-0.065, 0], [0, -0.065]]}
      - {at: 0.130, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.432, points: [[0.105, 0], [0, 0.105], [-0.105, 0], [0, -0.105]]}
      - {at: 0.542, points: [[0.089, 0], [0, 0.089], [-0.089, 0], [0, -0.089]]}
      - {at: 0.602, pole: true}
    material: *rubber
timeline:
  - {balloon: body, action: puff, frames: [1, 24], pressure: [0, 0.03], law: deceleration}
  - {balloon: neck_head, action: puff, frames: [1, 24], pressure: [0, 0.03], law: deceleration}
  - {balloon: ear_l, action: puff, frames: [1, 24], pressure: [0, 0.03], law: deceleration}
  - {balloon: ear_r, action: puff, frames: [1, 24], pressure: [0, 0.03], law: deceleration}
  - {balloon: leg_fl, action: puff, frames: [1, 24], pressure: [0, 0.03], law: deceleration}
  - {balloon: leg_fr, action: puff, frames: [1, 24], pressure: [0, 0.03], law: deceleration}
  - {balloon: leg_bl, action: puff, frames: [1, 24], pressure: [0, 0.03], law: deceleration}
  - {balloon: leg_br, action: puff, frames: [1, 24], pressure: [0, 0.03], law: deceleration}
  - {balloon: tail, action: puff, frames: [1, 24], pressure: [0, 0.03], law: deceleration}
