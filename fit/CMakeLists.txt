find_package(Ceres REQUIRED)

kx_add_library(fit
  SOURCES src/gauss.cpp src/cylinder.cpp src/circle.cpp src/anneal.cpp src/robust.cpp src/diagnostics.cpp src/extract.cpp src/read.cpp src/fasteners.cpp src/limits.cpp src/sweep.cpp src/brep_cues.cpp
  DEPS kx::model kx::core Eigen3::Eigen
  PRIVATE_DEPS Ceres::ceres nlohmann_json::nlohmann_json)
