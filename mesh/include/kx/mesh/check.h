// Input checks on one part: what is an error, what is a warning, what is repaired.
#pragma once

#include "kx/core/assembly.h"

#include <string>
#include <string_view>
#include <vector>

namespace kx {

/// Largest coordinate magnitude accepted (model units). Beyond it a file is taken as corrupt: at 1e9
/// even a metre-unit model would span a million kilometres, and float precision is long gone.
inline constexpr double kMaxCoordinate = 1e9;

/// Checks and repairs one part in place:
/// - errors (InputError naming part and file): no vertices or faces, an index out of range, a non-finite
///   or absurd coordinate, nothing left but degenerate triangles;
/// - repairs, counted in the report: identical vertices welded, unreferenced vertices dropped,
///   degenerate and duplicate triangles dropped, faces re-oriented consistently across manifold edges,
///   and outward (positive volume) on every closed component;
/// - warnings (appended, one line each): open, non-manifold, re-oriented, dropped triangles.
MeshReport check_part(Part& part, std::vector<std::string>& warnings);

/// Checks a PLY file's bytes as the mesh reader does before OpenMesh reads them: the header, counts the
/// file's size can hold, the body against the header. Throws InputError naming `origin` and the problem.
/// The point-cloud reader checks its PLY files with it too.
void check_ply(std::string_view bytes, const std::string& origin);

/// Throws InputError if two parts share a name.
void check_unique_names(const std::vector<Part>& parts);

}  // namespace kx
