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
  color rgb <1.2, 1.068006, 0.944894>
}
light_source {
  <4, 2, -3>
  color rgb <0.159274, 0.223994, 0.5>
  fade_distance 6
  fade_power 2
}
background { color rgb <0.890005, 0.848088, 0.748414> }
