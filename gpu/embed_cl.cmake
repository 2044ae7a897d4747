# Concatenates PARTS into a C++ raw string kProgramSource in OUT.
string(REPLACE "," ";" PARTS "${PARTS}")
set(src "#pragma OPENCL EXTENSION cl_khr_fp64 : enable\n")
foreach(p ${PARTS})
  file(READ ${p} text)
  string(APPEND src "${text}\n")
endforeach()
file(WRITE ${OUT} "// Generated from trimath.h and the .cl kernels; do not edit.\n#pragma once\nstatic const char* const kProgramSource = R\"KXCL(\n${src})KXCL\";\n")
