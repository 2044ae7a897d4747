# The kinetic model (MODEL.md): its types, JSON reader and writer, comparison of two models, the table.
kx_add_library(model
  SOURCES src/json.cpp src/compare.cpp src/table.cpp
  DEPS kx::core Eigen3::Eigen
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
