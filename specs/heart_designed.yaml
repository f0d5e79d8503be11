# Designed by `povballoon design specs/heart_target.yaml --balloon heart --ratio 2 -o specs/heart_designed.yaml --max-iterations 16`:
# balloon 'heart' rests as the keyframes below and, blown to 2 times its rest volume over all 12 frames,
# comes out as heart_target.yaml draws it (RMS 0.58%, max 2.87% of its size).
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
      - {at: 0, points: [[0.075, 0], [0, 0.075], [-0.075, 0], [0, -0.075]], thickness: 0.04}
      - {at: 0.05, points: [[0.045, 0], [0, 0.045], [-0.045, 0], [0, -0.045]], thickness: 0.04}
      - {at: 0.14524, points: [[0.06777, 0.00011], [-0.00003, 0.07764], [-0.06763, 0.00014], [-0.00002, -0.07128]], thickness: 0.02}
      - {at: 0.21668, points: [[0.08864, 0.00015], [0.07068, 0.07095], [-0.00007, 0.08421], [-0.07384, 0.07396], [-0.08578, 0.00026], [-0.05786, -0.05786], [0, -0.08994], [0.05365, -0.0537]]}
      - {at: 0.29605, points: [[0.16039, -0.06211], [0.10269, 0.04203], [0.0099, 0.17788], [0.0004, 0.19416], [-0.00637, 0.17559], [-0.11028, 0.04622], [-0.16795, -0.05814], [-0.18666, -0.08224], [-0.16152, -0.08539], [-0.04668, -0.11372], [-0.00125, -0.1312], [0.04746, -0.10732], [0.16716, -0.08968], [0.23054, -0.09964]]}
      - {at: 0.35161, points: [[0.27577, -0.05427], [0.17278, 0.02307], [0.06827, 0.16701], [0.02618, 0.2917], [-0.02904, 0.32241], [-0.05698, 0.16674], [-0.19393, 0.01763], [-0.2874, -0.06468], [-0.32385, -0.15981], [-0.12459, -0.15932], [-0.02979, -0.18957], [0.0871, -0.14892], [0.21785, -0.176], [0.3689, -0.13719]]}
      - {at: 0.40717, points: [[0.41185, 0.0053], [0.25295, 0.15334], [0.11996, 0.33927], [0.00006, 0.53783], [-0.12211, 0.34059], [-0.24964, 0.15055], [-0.40125, -0.00169], [-0.48755, -0.18821], [-0.32904, -0.32636], [-0.07008, -0.25423], [0.00256, -0.26992], [0.07187, -0.26206], [0.32785, -0.32488], [0.49406, -0.18992]]}
      - {at: 0.4786, points: [[0.53645, 0.05072], [0.33262, 0.17694], [0.11216, 0.45132], [-0.00826, 0.66139], [-0.13336, 0.45447], [-0.24395, 0.25253], [-0.53575, 0.02265], [-0.6171, -0.20093], [-0.52047, -0.40645], [-0.18551, -0.47505], [-0.02123, -0.31165], [0.19055, -0.43905], [0.42058, -0.45285], [0.61847, -0.17326]]}
      - {at: 0.55003, points: [[0.58586, 0.06828], [0.3296, 0.21579], [0.1336, 0.39598], [0.00092, 0.71219], [-0.17963, 0.42618], [-0.31858, 0.20292], [-0.55855, 0.05464], [-0.66903, -0.2477], [-0.45531, -0.52603], [-0.06097, -0.46812], [0.00006, -0.32707], [0.07958, -0.42851], [0.44569, -0.50827], [0.66641, -0.24705]]}
      - {at: 0.6929, points: [[0.55167, 0.07031], [0.28925, 0.18274], [0.16243, 0.39101], [0.00086, 0.70836], [-0.21824, 0.42742], [-0.27669, 0.17286], [-0.52109, 0.05337], [-0.60987, -0.22731], [-0.40724, -0.46131], [-0.07369, -0.3953], [-0.00001, -0.27803], [0.0842, -0.38019], [0.40905, -0.46688], [0.62912, -0.23198]]}
      - {at: 0.80402, points: [[0.33764, 0.00315], [0.17914, 0.10316], [0.12971, 0.29997], [0.00029, 0.48337], [-0.14215, 0.30939], [-0.17996, 0.10784], [-0.32367, -0.00695], [-0.40517, -0.15566], [-0.26708, -0.25224], [-0.06188, -0.17815], [0.00635, -0.20525], [0.07139, -0.22287], [0.27598, -0.27572], [0.42739, -0.16186]]}
      - {at: 0.88339, points: [[0.204, -0.00015], [0.16904, 0.16868], [0.00016, 0.21008], [-0.16174, 0.16174], [-0.19847, 0.00068], [-0.12001, -0.1191], [0.0001, -0.17185], [0.11852, -0.11688]]}
      - {at: 0.95641, pole: true}
    material: {color: [0.88, 0.05, 0.16], filter: 0.2, phong: 0.9, phong_size: 80, reflection: 0.05}
timeline:
  - {balloon: heart, action: inflate, frames: [1, 12], volume: [1, 2], law: linear}
