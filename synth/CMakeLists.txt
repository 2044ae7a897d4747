# The generator: mechanisms with their true model, in random poses, tessellated as CAD exporters do.
kx_add_library(synth
  SOURCES src/synth.cpp src/mesher.cpp src/basic.cpp src/servo.cpp src/cad.cpp
  DEPS kx::model kx::mesh)
