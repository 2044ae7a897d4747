find_package(OpenMesh REQUIRED)

kx_add_library(mesh
  SOURCES src/mesh.cpp src/parse.cpp src/read.cpp src/check.cpp src/model_json.cpp src/synth.cpp src/urdf.cpp
  DEPS kx::core Eigen3::Eigen
  PRIVATE_DEPS OpenMeshCore nlohmann_json::nlohmann_json)
