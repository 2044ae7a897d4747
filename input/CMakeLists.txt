# Input dispatch: the registry of sources (meshes, point clouds), each opening its input as the geometry the
# extraction reads. The one module that knows every reader; the command line asks it what an input is.
kx_add_library(input
  SOURCES src/sources.cpp
  DEPS kx::core kx::fit kx::gpu
  PRIVATE_DEPS kx::mesh kx::cloud)
