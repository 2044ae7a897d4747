// Byte-level checks of point-cloud files before PCL reads them. Pure functions of the file's bytes, so
// they can be fuzzed; every malformation throws InputError naming `origin` (and the line) and the problem.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace kx::cloud::detail {

struct PcdField {
  std::string name;
  int size = 4;          ///< bytes per value: 1, 2, 4 or 8
  char type = 'F';       ///< I (signed), U (unsigned), F (floating point)
  std::int64_t count = 1;  ///< values; padding ('_') may step back with a negative count in binary data
  std::int64_t offset = 0;  ///< bytes from the start of a point (binary layout): the running sum of SIZE x COUNT
};

enum class PcdData { ascii, binary, binary_compressed };

/// A PCD file as checked: its layout, and what PCL is to be given.
struct PcdLayout {
  std::vector<PcdField> fields;
  std::size_t point_step = 0;   ///< bytes per point, the sum of size x count
  std::uint32_t width = 0, height = 1, points = 0;
  PcdData data = PcdData::ascii;
  std::size_t body = 0;         ///< offset of the first byte after the DATA line
  int x = -1, y = -1, z = -1;   ///< field indices
  int nx = -1, ny = -1, nz = -1;  ///< field indices of normal_x/y/z, -1 when absent (all three or none)
  /// The header rewritten canonically (every keyword once, in PCL's order, ending with the DATA line):
  /// PCL's header parser reads exactly what was checked here.
  std::string canonical_header;
  /// ascii only: the body rewritten one point per line, values separated by one space, each a number of
  /// its field's type (non-finite values of fields other than x y z written as nan).
  std::string canonical_ascii;
};

/// Largest point a PCD may declare, in bytes (a sum of SIZE x COUNT over its fields).
inline constexpr std::size_t kMaxPcdPointBytes = std::size_t{1} << 20;

/// Checks a PCD file: the header's keywords (VERSION, FIELDS/COLUMNS, SIZE, TYPE, COUNT, WIDTH,
/// HEIGHT, VIEWPOINT, POINTS, DATA; each at most once, comments allowed), their counts and values,
/// POINTS = WIDTH x HEIGHT, fields x y z present as F 4 or F 8 with COUNT 1, and the body against the
/// header: ascii one line of the declared values per point, each a number of its type, no more and no
/// fewer lines than POINTS; binary POINTS x point bytes, then only zeros (PCL's writer pads); and
/// binary_compressed its two sizes, the compressed one within the file (then only zeros) and the
/// uncompressed one the header's, within what LZF can expand.
/// Non-finite and absurd (beyond 1e9) x y z values in ascii are reported with the point's index.
PcdLayout check_pcd(std::string_view bytes, const std::string& origin);

/// What a PLY header says about faces, read without throwing (for telling clouds from meshes).
struct PlyKind {
  bool header_ok = false;    ///< 'ply' magic, a format line and end_header found
  bool has_vertices = false; ///< an element 'vertex' with a count above 0
  bool has_faces = false;    ///< an element 'face' with a count above 0
  std::vector<std::string> elements;  ///< element names in order
};
/// Reads the header at the start of `head` (which may be only the file's first bytes).
PlyKind scan_ply_header(std::string_view head);

/// Checks a point-cloud PLY: the mesh reader's full check of header and body (check_ply_header), and
/// elements limited to 'vertex', 'camera' (PCL writes one) and an empty 'face'.
void check_ply_cloud(std::string_view bytes, const std::string& origin);

}  // namespace kx::cloud::detail
