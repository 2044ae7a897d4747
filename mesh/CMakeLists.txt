find_package(OpenMesh REQUIRED)
# STEP: OpenCASCADE's XCAF reader and BRepMesh; its headers are included by mesh/src/step.cpp only.
find_package(OpenCASCADE REQUIRED)

kx_add_library(mesh
  SOURCES src/mesh.cpp src/parse.cpp src/read.cpp src/check.cpp src/files.cpp src/step.cpp
  DEPS kx::core Eigen3::Eigen
  PRIVATE_DEPS OpenMeshCore
    TKXDESTEP TKXCAF TKSTEP TKXSBase TKLCAF TKCAF TKCDF TKMesh TKTopAlgo TKGeomAlgo TKBRep TKGeomBase TKG3d TKG2d TKMath TKernel)
target_include_directories(kx_mesh SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
