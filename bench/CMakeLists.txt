# Benchmarks, run on demand (not part of ctest). See README.md in this folder.
find_package(fcl 0.7 REQUIRED)

add_executable(kx_fcl_peer fcl_peer.cpp)
target_link_libraries(kx_fcl_peer PRIVATE fcl)
kx_warnings(kx_fcl_peer)

add_executable(kx_bench_contacts contacts_bench.cpp)
target_link_libraries(kx_bench_contacts PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(kx_bench_contacts PRIVATE
  KX_BENCH_KINEX="$<TARGET_FILE:kinex>"
  KX_BENCH_PEER="$<TARGET_FILE:kx_fcl_peer>"
  KX_BENCH_POCL_CACHE="${CMAKE_BINARY_DIR}/pocl-cache")
add_dependencies(kx_bench_contacts kinex kx_fcl_peer)
kx_warnings(kx_bench_contacts)

add_executable(kx_bench_extract extract_accuracy.cpp)
target_link_libraries(kx_bench_extract PRIVATE kx::fit kx::mesh kx::synth kx::gpu)
target_compile_definitions(kx_bench_extract PRIVATE KX_BENCH_SHARED="${PROJECT_SOURCE_DIR}/../shared")
kx_warnings(kx_bench_extract)

add_executable(kx_bench_cloud cloud_accuracy.cpp)
target_link_libraries(kx_bench_cloud PRIVATE kx::cloud kx::fit kx::mesh kx::synth)
kx_warnings(kx_bench_cloud)

add_executable(kx_bench_limits limits_bench.cpp)
target_link_libraries(kx_bench_limits PRIVATE kx::fit kx::mesh kx::synth kx::gpu)
kx_warnings(kx_bench_limits)

add_executable(kx_bench_query query_bench.cpp)
target_link_libraries(kx_bench_query PRIVATE kx::fit kx::mesh kx::synth kx::gpu)
kx_warnings(kx_bench_query)

add_executable(kx_bench_real real_bench.cpp)
target_include_directories(kx_bench_real PRIVATE ${PROJECT_SOURCE_DIR}/tests/util)
target_link_libraries(kx_bench_real PRIVATE kx::fit kx::mesh kx::gpu nlohmann_json::nlohmann_json)
target_compile_definitions(kx_bench_real PRIVATE KX_BENCH_SHARED="${PROJECT_SOURCE_DIR}/../shared")
kx_warnings(kx_bench_real)

# STEP: reading and tessellating (serial, parallel) against the extraction that follows.
find_package(OpenCASCADE REQUIRED)
add_executable(kx_bench_step step_bench.cpp)
target_include_directories(kx_bench_step PRIVATE ${PROJECT_SOURCE_DIR}/tests/util)
target_include_directories(kx_bench_step SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(kx_bench_step PRIVATE kx::fit kx::mesh kx::gpu TKXDESTEP TKXCAF TKSTEP TKXSBase TKLCAF TKCAF TKCDF TKBO TKPrim TKTopAlgo
  TKBRep TKGeomBase TKG3d TKG2d TKMath TKernel)
kx_warnings(kx_bench_step)

add_executable(kx_bench_normals normals_bench.cpp)
target_link_libraries(kx_bench_normals PRIVATE kx::cloud kx::mesh)
target_compile_definitions(kx_bench_normals PRIVATE KX_BENCH_SHARED="${PROJECT_SOURCE_DIR}/../shared")
kx_warnings(kx_bench_normals)
