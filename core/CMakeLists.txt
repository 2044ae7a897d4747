# What every module shares and no module owns: the error types that map to exit codes, one parallel-for,
# and writing outputs (atomic files, safe file names). No dependency beyond the standard library.
find_package(Threads REQUIRED)

kx_add_library(core
  SOURCES src/parallel.cpp src/files.cpp
  DEPS Threads::Threads)
