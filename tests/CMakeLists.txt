find_package(GTest REQUIRED)
include(GoogleTest)

# Shared test helpers: temporary folders, small mesh builders, file writers.
add_library(kx_testutil STATIC util/testutil.cpp)
target_include_directories(kx_testutil PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/util)
target_link_libraries(kx_testutil PUBLIC kx::mesh kx::model kx::synth GTest::gtest nlohmann_json::nlohmann_json)
target_compile_definitions(kx_testutil PUBLIC
  KINEX_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
  KINEX_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  KINEX_BINARY="$<TARGET_FILE:kinex>")
kx_warnings(kx_testutil)

# PoCL keeps its kernel cache here; without a writable cache folder it shows no device at all.
set(KINEX_TEST_ENV "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache")

function(kx_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE kx_testutil GTest::gtest_main)
  kx_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "${KINEX_TEST_ENV}")
endfunction()

kx_add_test(core_test core/core_test.cpp)

kx_add_test(mesh_test mesh/read_test.cpp mesh/check_test.cpp)
target_include_directories(mesh_test PRIVATE ${PROJECT_SOURCE_DIR}/mesh/src)

kx_add_test(model_test model/model_test.cpp model/compare_test.cpp)
target_link_libraries(model_test PRIVATE kx::model kx::synth)

kx_add_test(synth_test synth/synth_test.cpp)
target_link_libraries(synth_test PRIVATE kx::synth kx::gpu)

kx_add_test(export_test export/urdf_test.cpp export/tree_test.cpp)
target_link_libraries(export_test PRIVATE kx::export kx::synth kx::fit)
kx_add_test(cli_test cli/cli_test.cpp cli/batch_test.cpp cli/corpus_test.cpp cli/faults_test.cpp cli/merge_test.cpp cli/slurm_test.cpp)
add_dependencies(cli_test kinex)

kx_add_test(gpu_test gpu/contacts_test.cpp)
target_link_libraries(gpu_test PRIVATE kx::gpu)
target_include_directories(gpu_test PRIVATE ${PROJECT_SOURCE_DIR}/gpu/src)

kx_add_test(fit_test fit/axis_test.cpp fit/circles_test.cpp)
target_link_libraries(fit_test PRIVATE kx::fit)

# Extraction end to end (generated mechanisms, and the real assemblies where ../shared is present).
kx_add_test(extract_test fit/extract_test.cpp)
target_link_libraries(extract_test PRIVATE kx::fit kx::gpu)

# Point clouds: PCD/PLY reading and its checks, sampling, normals.
kx_add_test(cloud_test cloud/cloud_test.cpp)
target_link_libraries(cloud_test PRIVATE kx::cloud kx::mesh)

# Input dispatch: the mesh format registry and the input sources.
kx_add_test(input_test input/input_test.cpp)
target_link_libraries(input_test PRIVATE kx::input kx::cloud)

# Extraction from point clouds end to end (library and command line).
kx_add_test(cloud_extract_test cloud/cloud_extract_test.cpp)
target_link_libraries(cloud_extract_test PRIVATE kx::cloud kx::fit)
add_dependencies(cloud_extract_test kinex)

# The simulator formats loaded by the simulators' own libraries (Debian's libmujoco-dev and
# libsdformat-dev, test-only: kinex itself never links them). Without them the tests are not built.
find_package(mujoco CONFIG QUIET)
if(mujoco_FOUND)
  kx_add_test(mjcf_test export/mjcf_test.cpp)
  target_link_libraries(mjcf_test PRIVATE kx::export kx::synth mujoco::mujoco)
  add_dependencies(mjcf_test kinex)
else()
  message(STATUS "MuJoCo not found (libmujoco-dev): mjcf_test not built")
endif()
find_package(sdformat12 CONFIG QUIET)
if(sdformat12_FOUND)
  kx_add_test(sdf_test export/sdf_test.cpp)
  target_link_libraries(sdf_test PRIVATE kx::export kx::synth sdformat12::sdformat12)
else()
  message(STATUS "sdformat 12 not found (libsdformat-dev): sdf_test not built")
endif()

# The HTML page in headless Chromium (skipped where chromium is not installed); its screenshot is left in
# test-artefacts/ of the build folder.
kx_add_test(html_test export/html_test.cpp)
target_link_libraries(html_test PRIVATE kx::export kx::synth)
target_compile_definitions(html_test PRIVATE KINEX_TEST_ARTEFACTS="${CMAKE_BINARY_DIR}/test-artefacts")
add_dependencies(html_test kinex)

# STEP input: assemblies written through OpenCASCADE's writer and read back (mesh/src/step.cpp), extracted.
find_package(OpenCASCADE REQUIRED)
kx_add_test(step_test mesh/step_test.cpp)
target_link_libraries(step_test PRIVATE kx::fit kx::gpu TKXDESTEP TKXCAF TKSTEP TKXSBase TKLCAF TKCAF TKCDF TKBO TKPrim TKTopAlgo TKBRep TKGeomBase
  TKG3d TKG2d TKMath TKernel)
target_include_directories(step_test SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
add_dependencies(step_test kinex)
