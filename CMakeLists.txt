cmake_minimum_required(VERSION 3.20)
# C is enabled because PCL's config pulls VTK, whose targets need MPI's C target.
project(kinex VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(KINEX_BUILD_TESTS "Build the GoogleTest suite" ON)
option(KINEX_BUILD_BENCH "Build the benchmarks in bench/" ON)
option(KINEX_FUZZ "Build libFuzzer targets (clang only)" OFF)

# lld links PCL-heavy targets several times faster than the default linker.
find_program(KINEX_LLD ld.lld)
if(KINEX_LLD)
  add_link_options(-fuse-ld=lld)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)

# kx_add_library(NAME SOURCES ... DEPS ... PRIVATE_DEPS ...)
# One library per top-level folder, the same recipe for each: public headers in include/kx/<name>/,
# private ones in src/, alias kx::<name>, warnings as the project keeps them.
function(kx_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(kx_${name} STATIC ${ARG_SOURCES})
  add_library(kx::${name} ALIAS kx_${name})
  target_include_directories(kx_${name}
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(kx_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  kx_warnings(kx_${name})
endfunction()

function(kx_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra)
endfunction()

add_subdirectory(core)
add_subdirectory(model)
add_subdirectory(mesh)
add_subdirectory(synth)
add_subdirectory(export)
add_subdirectory(fit)
add_subdirectory(gpu)
add_subdirectory(cloud)
add_subdirectory(input)
add_subdirectory(cli)
if(KINEX_BUILD_BENCH)
  add_subdirectory(bench)
endif()

if(KINEX_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(KINEX_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
