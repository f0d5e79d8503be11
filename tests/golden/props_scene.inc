// povballoon scene include: everything shared by the frames of one storyboard.
// Generated; do not edit.
global_settings {
  assumed_gamma 1.0
  ambient_light rgb <0.2, 0.2, 0.2>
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
// the floor
plane {
  y, 0
  texture {
    pigment { color rgbft <0.447988, 0.420033, 0.342392, 0, 0> }
    finish {
      ambient 1
      diffuse 0.7
      phong 0
      phong_size 40
      specular 0
      roughness 0.05
      reflection { 0.1 }
    }
  }
  interior { ior 1 }
}
// prop 1: sphere
sphere {
  <1.5, 0.3, 0.5>, 0.3
  texture {
    pigment { color rgbft <0.033105, 0.214041, 0.787412, 0, 0> }
    finish {
      ambient 1
      diffuse 0.7
      phong 0
      phong_size 40
      specular 0
      roughness 0.05
      reflection { 0 }
    }
  }
  interior { ior 1 }
}
// prop 2: box
box {
  <-2, 0, 0>, <-1.5, 0.5, 0.5>
  texture {
    pigment { color rgbft <0.603827, 0.603827, 0.603827, 0, 0> }
    finish {
      ambient 1
      diffuse 0.7
      phong 0
      phong_size 40
      specular 0
      roughness 0.05
      reflection { 0 }
    }
  }
  interior { ior 1 }
}
// prop 3: cylinder
cylinder {
  <1, 0, 1>, <1, 1, 1>, 0.1
  texture {
    pigment { color rgbft <0.603827, 0.603827, 0.603827, 0, 0> }
    finish {
      ambient 1
      diffuse 0.7
      phong 0.6
      phong_size 30
      specular 0
      roughness 0.05
      reflection { 0 }
    }
  }
  interior { ior 1 }
}
// prop 4: plane
plane {
  <0, 0, -1>, -4
  texture {
    pigment { color rgbft <0.787412, 0.787412, 0.890005, 0, 0> }
    finish {
      ambient 1
      diffuse 0.7
      phong 0
      phong_size 40
      specular 0
      roughness 0.05
      reflection { 0 }
    }
  }
  interior { ior 1 }
}
