// The scene of whitted_spheres.json in POV-Ray 3.7's conventions, for bench/whitted/run_whitted_bench.sh.
// POV-Ray is left-handed (z into the screen): every z here is the JSON's negated, so both
// programs show the same picture. Lights: POV-Ray's diffuse term has no 1/pi and its point lights
// no inverse-square falloff, so each light's colour is intensity / (2 pi) with fade_distance 1 and
// fade_power 2 (attenuation 2 / (1 + d^2), about 2 / d^2 at these distances).
#version 3.7;
global_settings { assumed_gamma 1.0 max_trace_level 8 ambient_light rgb <0.05, 0.05, 0.05> }
camera { perspective location <0, 1.5, -6> look_at <0, 0.8, 0> right x up y angle 40 }
background { rgb <0.55, 0.72, 0.95> }
light_source { <4, 6, -5> color rgb 9.549 fade_distance 1 fade_power 2 }
light_source { <-5, 4, -3> color rgb 4.775 fade_distance 1 fade_power 2 }
mesh {
  triangle { <-50, 0, 50>, <50, 0, -50>, <50, 0, 50> }
  triangle { <-50, 0, 50>, <-50, 0, -50>, <50, 0, -50> }
  texture { pigment { rgb 0.6 } finish { ambient 0.5 diffuse 1 reflection 0.15 } }
}
sphere { <-1.6, 0.9, 0>, 0.9
  texture { pigment { rgb 0.05 } finish { ambient 0.4 diffuse 1 specular 0.5 roughness 0.0025 reflection 0.9 } } }
sphere { <0.2, 0.7, -1.2>, 0.7
  texture { pigment { rgbf <1, 1, 1, 0.95> } finish { ambient 0 diffuse 0.02 specular 0.6 roughness 0.003 reflection { 0.04 } } }
  interior { ior 1.5 } }
sphere { <1.7, 0.6, 0.4>, 0.6
  texture { pigment { rgb <0.7, 0.1, 0.1> } finish { ambient 1 diffuse 1 phong 0.5 phong_size 64 } } }
sphere { <0.4, 0.4, 1.6>, 0.4
  texture { pigment { rgb <0.5, 0.35, 0.1> } finish { ambient 1 diffuse 1 phong 0.5 phong_size 64 reflection 0.3 } } }
sphere { <-0.4, 0.3, -2.2>, 0.3
  texture { pigment { rgb <0.1, 0.2, 0.7> } finish { ambient 1 diffuse 1 } } }
