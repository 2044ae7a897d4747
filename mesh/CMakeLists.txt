find_package(OpenMesh REQUIRED)
# STEP: OpenCASCADE's XCAF reader and BRepMesh, in a module of their own (libkx_step.so, from step.cpp, the
# only file including OpenCASCADE), loaded by step_reader.cpp for a STEP input only: kinex does not map
# OpenCASCADE (nor the X11 and OpenGL libraries it pulls in) for any other input.
find_package(OpenCASCADE REQUIRED)

find_package(Threads REQUIRED)
add_library(kx_step MODULE src/step.cpp ${PROJECT_SOURCE_DIR}/core/src/files.cpp ${PROJECT_SOURCE_DIR}/core/src/parallel.cpp)
target_include_directories(kx_step PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/core/include)
target_include_directories(kx_step SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(kx_step PRIVATE Eigen3::Eigen Threads::Threads
  TKXDESTEP TKXCAF TKSTEP TKXSBase TKLCAF TKCAF TKCDF TKMesh TKTopAlgo TKGeomAlgo TKBRep TKGeomBase TKG3d TKG2d TKMath TKernel)
set_target_properties(kx_step PROPERTIES PREFIX "lib" OUTPUT_NAME kx_step)
kx_warnings(kx_step)
# The child process that runs it (fork and exec: a fresh image holds none of the parent threads' locks),
# written beside the module.
add_executable(kx_step_reader src/step_child_main.cpp)
target_link_libraries(kx_step_reader PRIVATE ${CMAKE_DL_LIBS})
set_target_properties(kx_step_reader PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
kx_warnings(kx_step_reader)

kx_add_library(mesh
  SOURCES src/stl.cpp src/obj.cpp src/ply_off.cpp src/openmesh.cpp src/formats.cpp src/read.cpp src/check.cpp src/step_reader.cpp
  DEPS kx::core Eigen3::Eigen
  PRIVATE_DEPS OpenMeshCore ${CMAKE_DL_LIBS})
target_compile_definitions(kx_mesh PRIVATE KINEX_STEP_MODULE="$<TARGET_FILE:kx_step>" KINEX_STEP_READER="$<TARGET_FILE:kx_step_reader>")
add_dependencies(kx_mesh kx_step kx_step_reader)
