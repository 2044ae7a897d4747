find_package(OpenCL REQUIRED)

# The OpenCL program is trimath.h followed by the kernels, embedded as a string at build time, so the
# device runs exactly the math the CPU backend compiles.
set(KX_CL_PARTS ${CMAKE_CURRENT_SOURCE_DIR}/src/kernels/trimath.h ${CMAKE_CURRENT_SOURCE_DIR}/src/kernels/tri_contacts.cl)
string(REPLACE ";" "," KX_CL_PARTS_ARG "${KX_CL_PARTS}")
set(KX_CL_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/kernels/program_source.h)
add_custom_command(
  OUTPUT ${KX_CL_HEADER}
  COMMAND ${CMAKE_COMMAND} -DOUT=${KX_CL_HEADER} "-DPARTS=${KX_CL_PARTS_ARG}" -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_cl.cmake
  DEPENDS ${KX_CL_PARTS} ${CMAKE_CURRENT_SOURCE_DIR}/embed_cl.cmake
  COMMENT "Embedding the OpenCL program")

kx_add_library(gpu
  SOURCES src/obbtree.cpp src/contacts.cpp src/penetration.cpp src/cpu_backend.cpp src/opencl_backend.cpp src/geometry.cpp ${KX_CL_HEADER}
  DEPS kx::core kx::fit
  PRIVATE_DEPS OpenCL::OpenCL)
target_include_directories(kx_gpu PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
