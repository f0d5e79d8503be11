// povballoon scene include: everything shared by the frames of one storyboard.
// Generated; do not edit.
global_settings {
  assumed_gamma 1.0
  ambient_light rgb <0.1, 0.1, 0.1>
  max_trace_level 16
  adc_bailout 0.02
}

camera {
  perspective
  location <0, 1, -6>
  look_at <0, 1, 0>
  right x*1.333333
  angle 40
}
light_source {
  <-5, 8, -8>
  color rgb <1, 1, 1>
}
background { color rgb <0.890005, 0.848088, 0.748414> }
// the background image, on a rectangle behind the scene that fills the view
polygon {
  5, <0, 0>, <1, 0>, <1, 1>, <0, 1>, <0, 0>
  texture {
    pigment { image_map { png "tex_background.png" once interpolate 2 } }
    finish { ambient 0 diffuse 0 emission 1 }
  }
  matrix <13.233958, 0, 0, 0, 9.925468, 0, 0, 0, 1, -6.616979, -3.962734, 12>
  no_shadow
}
