// Byte-level parsers for the formats kinex reads itself. Pure functions of the file's bytes, so the
// fuzzers drive them directly. Every malformation throws InputError naming `origin` and the problem.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace kx::detail {

/// Triangle soup: V is 3 doubles per vertex, F 3 indices per triangle (indices valid by construction).
struct Soup {
  std::vector<double> V;
  std::vector<std::int32_t> F;
};

/// Binary STL when the size matches its triangle count (84 + 50 n bytes), ASCII when it reads as
/// `solid ... facet ... endsolid`; anything else is reported (truncated, count mismatch, garbage).
Soup parse_stl(std::string_view bytes, const std::string& origin);

/// The same, read from a file: binary STL is streamed (the file is never held whole).
Soup read_stl_file(const std::string& path);

struct ObjObject {
  std::string name;  ///< from `o` (or `g` when the file has no `o`); empty before the first one
  Soup soup;
};
/// OBJ: `v`, `f` (polygons fan-triangulated, `i/t/n` and negative indices), `o`/`g` groups; other
/// statements ignored. Objects without faces are left out.
std::vector<ObjObject> parse_obj(std::string_view bytes, const std::string& origin);

/// Checks a PLY or OFF file before OpenMesh reads it: the magic word, the format, element counts that
/// are integers the file's size can hold (OpenMesh would otherwise try to allocate them), and the body
/// against the header, as OpenMesh reads it (it trusts every count and reads garbage as numbers):
/// each value a number, each list within the file, each face index in range. What OpenMesh would
/// misread is refused (other lists, integer coordinates in binary PLY, binary OFF).
void check_ply_header(std::string_view bytes, const std::string& origin);
void check_off_header(std::string_view bytes, const std::string& origin);

}  // namespace kx::detail
