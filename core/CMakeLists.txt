# What every module shares and no module owns: the error types that map to exit codes, one parallel-for,
# writing outputs (atomic files, safe file names) and the plain-data assembly (parts as vertex and face
# arrays, B-rep faces) that readers produce and every later stage reads. Eigen (header-only) is its one
# dependency beyond the standard library.
find_package(Threads REQUIRED)

kx_add_library(core
  SOURCES src/parallel.cpp src/files.cpp src/reading.cpp src/assembly.cpp
  DEPS Threads::Threads Eigen3::Eigen)
