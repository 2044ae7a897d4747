# Writers of the model for simulators: URDF (one file each writer).
kx_add_library(export
  SOURCES src/urdf.cpp
  DEPS kx::model kx::mesh)
