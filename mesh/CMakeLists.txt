find_package(OpenMesh REQUIRED)

kx_add_library(mesh
  SOURCES src/mesh.cpp src/parse.cpp src/read.cpp src/check.cpp
  DEPS kx::core Eigen3::Eigen
  PRIVATE_DEPS OpenMeshCore)
