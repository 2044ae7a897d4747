// The readers of the mesh formats that are not byte parsers of their own (parse.h). Parts come back
// unchecked; the registry in formats.cpp lists every format.
#pragma once

#include "kx/mesh/io.h"

#include <string>
#include <vector>

namespace kx::detail {

/// PLY or OFF, one object (openmesh.cpp). STL and OBJ are read by their parsers (stl.cpp, obj.cpp,
/// parse.h) through the registry's entries; STEP by read_step (step.h).
std::vector<Part> read_ply_off(const std::string& path);

}  // namespace kx::detail
