# libFuzzer targets: the byte-level parsers (mesh/src/parse.h: stl.cpp, obj.cpp, ply_off.cpp; cloud/src/check.h), the part check (check_part) and the
# STEP reader (mesh/src/step.h), each
# built with -fsanitize=fuzzer,address,undefined. The mesh sources they reach are compiled here with the
# same instrumentation; OpenMesh (not instrumented) is kept out. Configure with CC=clang CXX=clang++.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "KINEX_FUZZ needs clang, whose runtime holds libFuzzer: configure with CC=clang CXX=clang++")
endif()

set(KX_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)

add_library(kx_fuzz_mesh STATIC ${PROJECT_SOURCE_DIR}/mesh/src/stl.cpp ${PROJECT_SOURCE_DIR}/mesh/src/obj.cpp
  ${PROJECT_SOURCE_DIR}/mesh/src/ply_off.cpp ${PROJECT_SOURCE_DIR}/mesh/src/check.cpp ${PROJECT_SOURCE_DIR}/core/src/reading.cpp)
target_include_directories(kx_fuzz_mesh PUBLIC ${PROJECT_SOURCE_DIR}/core/include ${PROJECT_SOURCE_DIR}/mesh/include ${PROJECT_SOURCE_DIR}/mesh/src)
target_link_libraries(kx_fuzz_mesh PUBLIC Eigen3::Eigen)
target_compile_options(kx_fuzz_mesh PUBLIC ${KX_SANITIZE} PRIVATE -fsanitize=fuzzer-no-link)
kx_warnings(kx_fuzz_mesh)

# The point-cloud checks (cloud/src/check.cpp: bytes only, no PCL), on the mesh ones they build upon.
add_library(kx_fuzz_cloud STATIC ${PROJECT_SOURCE_DIR}/cloud/src/check.cpp)
target_include_directories(kx_fuzz_cloud PUBLIC ${PROJECT_SOURCE_DIR}/cloud/src)
target_link_libraries(kx_fuzz_cloud PUBLIC kx_fuzz_mesh)
target_compile_options(kx_fuzz_cloud PUBLIC ${KX_SANITIZE} PRIVATE -fsanitize=fuzzer-no-link)
kx_warnings(kx_fuzz_cloud)

foreach(target fuzz_stl fuzz_obj fuzz_ply_off fuzz_check fuzz_pcd)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE kx_fuzz_mesh kx_fuzz_cloud)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer ${KX_SANITIZE})
  kx_warnings(${target})
endforeach()

# The STEP reader (mesh/src/step.cpp) on OpenCASCADE, which is not instrumented: kinex's side is.
find_package(OpenCASCADE REQUIRED)
add_library(kx_fuzz_step STATIC ${PROJECT_SOURCE_DIR}/mesh/src/step.cpp ${PROJECT_SOURCE_DIR}/mesh/src/step_reader.cpp
  ${PROJECT_SOURCE_DIR}/core/src/reading.cpp ${PROJECT_SOURCE_DIR}/core/src/files.cpp ${PROJECT_SOURCE_DIR}/core/src/parallel.cpp)
target_include_directories(kx_fuzz_step PUBLIC ${PROJECT_SOURCE_DIR}/core/include ${PROJECT_SOURCE_DIR}/mesh/include ${PROJECT_SOURCE_DIR}/mesh/src)
target_include_directories(kx_fuzz_step SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(kx_fuzz_step PUBLIC Eigen3::Eigen Threads::Threads ${CMAKE_DL_LIBS}
  TKXDESTEP TKXCAF TKSTEP TKXSBase TKLCAF TKCAF TKCDF TKMesh TKTopAlgo TKGeomAlgo TKBRep TKGeomBase TKG3d TKG2d TKMath TKernel)
target_compile_options(kx_fuzz_step PUBLIC ${KX_SANITIZE} PRIVATE -fsanitize=fuzzer-no-link)
kx_warnings(kx_fuzz_step)
add_executable(fuzz_step fuzz_step.cpp)
target_link_libraries(fuzz_step PRIVATE kx_fuzz_step)
target_compile_options(fuzz_step PRIVATE -fsanitize=fuzzer)
target_link_options(fuzz_step PRIVATE -fsanitize=fuzzer ${KX_SANITIZE})
kx_warnings(fuzz_step)
