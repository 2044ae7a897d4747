// PLY and OFF: the header and body checks run before OpenMesh reads a file (openmesh.cpp), as pure
// functions of the bytes that the fuzzers drive directly.
#include "parse.h"

#include "kx/core/assembly.h"
#include "kx/mesh/check.h"
#include "text.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>
#include <unordered_map>
#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <vector>

namespace kx::detail {
namespace {

struct PlyType {
  std::size_t size = 0;  ///< bytes; 0 for an unknown type name
  bool floating = false;
  bool is_signed = false;
};

PlyType ply_type(std::string_view t) {
  if (t == "char" || t == "int8") return {1, false, true};
  if (t == "uchar" || t == "uint8") return {1, false, false};
  if (t == "short" || t == "int16") return {2, false, true};
  if (t == "ushort" || t == "uint16") return {2, false, false};
  if (t == "int" || t == "int32") return {4, false, true};
  if (t == "uint" || t == "uint32") return {4, false, false};
  if (t == "float" || t == "float32") return {4, true, true};
  if (t == "double" || t == "float64") return {8, true, true};
  return {};
}

// An integer of a binary PLY body (t is an integer type of at most 4 bytes).
std::int64_t ply_int(const char* p, const PlyType& t, bool big_endian) {
  std::uint64_t u = 0;
  for (std::size_t i = 0; i < t.size; ++i) u = (u << 8) | static_cast<unsigned char>(p[big_endian ? i : t.size - 1 - i]);
  if (t.is_signed && ((u >> (8 * t.size - 1)) & 1u)) return static_cast<std::int64_t>(u) - (std::int64_t{1} << (8 * t.size));
  return static_cast<std::int64_t>(u);
}

struct PlyProperty {
  std::string name;
  PlyType type;   ///< the value, or a list's items
  PlyType count;  ///< a list's length; size 0 for a scalar
  std::size_t line = 0;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::size_t min_bytes = 0;
  std::vector<PlyProperty> props;
};

}  // namespace

void check_ply_header(std::string_view b, const std::string& origin) {
  if (b.empty()) throw InputError(origin + ": empty file");
  std::size_t pos = 0, line_no = 0;
  bool ascii = true, big_endian = false, have_format = false, ended = false;
  std::vector<PlyElement> elements;
  auto fail = [&](const std::string& what) { throw InputError(origin + ":" + std::to_string(line_no) + ": " + what); };
  while (pos < b.size() && !ended) {
    std::size_t e = b.find('\n', pos);
    if (e == std::string_view::npos) e = b.size();
    const auto w = words(b.substr(pos, e - pos));
    pos = e + 1;
    ++line_no;
    if (line_no == 1) {
      if (w.size() != 1 || w[0] != "ply") fail("not a PLY file (first line is not 'ply')");
      continue;
    }
    if (w.empty() || w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "format") {
      if (w.size() != 3 || (w[1] != "ascii" && w[1] != "binary_little_endian" && w[1] != "binary_big_endian"))
        fail("malformed 'format' line");
      ascii = w[1] == "ascii";
      big_endian = w[1] == "binary_big_endian";
      have_format = true;
    } else if (w[0] == "element") {
      std::uint64_t n = 0;
      if (w.size() != 3 || !to_count(w[2], n)) fail("malformed 'element' line (count must be a whole number)");
      elements.push_back({std::string(w[1]), n, 0, {}});
    } else if (w[0] == "property") {
      if (elements.empty()) fail("'property' before any 'element'");
      PlyProperty p;
      p.line = line_no;
      if (w.size() >= 5 && w[1] == "list") {
        p.count = ply_type(w[2]);
        p.type = ply_type(w[3]);
        p.name = std::string(w[4]);
        if (!p.count.size || !p.type.size) fail("unknown property type");
        elements.back().min_bytes += ascii ? 2 : p.count.size;
      } else {
        if (w.size() != 3 || !ply_type(w[1]).size) fail("malformed 'property' line");
        p.type = ply_type(w[1]);
        p.name = std::string(w[2]);
        elements.back().min_bytes += ascii ? 2 : p.type.size;
      }
      elements.back().props.push_back(std::move(p));
    } else if (w[0] == "end_header") {
      ended = true;
    } else {
      fail("unexpected '" + Tokens::printable(w[0]) + "' in the header");
    }
  }
  if (!have_format) throw InputError(origin + ": PLY header has no 'format' line");
  if (!ended) throw InputError(origin + ": PLY header has no 'end_header' (truncated?)");
  const std::uint64_t body = b.size() - std::min(pos, b.size());
  for (const auto& el : elements) {
    const std::uint64_t per = std::max<std::size_t>(1, el.min_bytes);
    if (el.count > body / per)
      throw InputError(origin + ": PLY header declares " + std::to_string(el.count) + " " + el.name + " elements, more than the " +
                       std::to_string(body) + " bytes after the header can hold (truncated?)");
  }

  // OpenMesh reads the elements up to the first 'face', each scalar property as one value and the face's
  // vertex_indices as its one list; its own loops trust every count. Anything else there would be
  // misread, so it is refused, and the body is walked here against the header.
  std::size_t last = elements.size();
  for (std::size_t k = 0; k < elements.size(); ++k)
    if (elements[k].name == "face") {
      last = k + 1;
      break;
    }
  std::uint64_t vertices = UINT64_MAX;  // known once a 'vertex' element precedes the faces
  for (std::size_t k = 0; k < last; ++k) {
    const PlyElement& el = elements[k];
    if (el.name == "vertex" && vertices == UINT64_MAX) vertices = el.count;
    for (const PlyProperty& p : el.props) {
      line_no = p.line;
      const bool indices = el.name == "face" && (p.name == "vertex_indices" || p.name == "vertex_index");
      if (p.count.size && !indices)
        fail("list property '" + Tokens::printable(p.name) + "' of element '" + Tokens::printable(el.name) +
             "' is not supported (the only list read is the face's vertex_indices)");
      if (indices && (!p.count.size || p.count.floating || p.type.floating))
        fail("vertex_indices must be a list of whole numbers (an integer count type and an integer index type)");
      if (!ascii && el.name == "vertex" && (p.name == "x" || p.name == "y" || p.name == "z") && !p.type.floating)
        fail("integer vertex coordinates are not supported in binary PLY (use float or double)");
    }
  }
  std::size_t at = std::min(pos, b.size());
  for (std::size_t k = 0; k < last; ++k) {
    const PlyElement& el = elements[k];
    const bool faces = el.name == "face";
    auto ends = [&](std::uint64_t i) {
      throw InputError(origin + ": the file ends after " + std::to_string(i) + " of " + std::to_string(el.count) + " " +
                       Tokens::printable(el.name) + " elements (truncated?)");
    };
    auto check_index = [&](long long idx) {
      if (faces && (idx < 0 || static_cast<std::uint64_t>(idx) >= vertices))
        fail("face refers to vertex " + std::to_string(idx) + ", but there are only " + std::to_string(vertices));
    };
    for (std::uint64_t i = 0; i < el.count; ++i) {
      if (ascii) {
        std::vector<std::string_view> w;
        while (w.empty()) {
          if (at >= b.size()) ends(i);
          std::size_t e = b.find('\n', at);
          if (e == std::string_view::npos) e = b.size();
          w = words(b.substr(at, e - at));
          at = e + 1;
          ++line_no;
        }
        std::size_t t = 0;
        for (const PlyProperty& p : el.props) {
          if (t >= w.size())
            fail("too few values for a " + Tokens::printable(el.name) + " element (" + std::to_string(w.size()) + " on the line)");
          if (p.count.size) {
            long long c = 0;
            if (!text_integer(w[t], c) || c < 0) fail(Tokens::quoted(w[t]) + " is not a list length");
            ++t;
            if (static_cast<unsigned long long>(c) > w.size() - t)
              fail("a list of " + std::to_string(c) + " values, but the line holds only " + std::to_string(w.size() - t) + " more");
            for (long long j = 0; j < c; ++j, ++t) {
              long long idx = 0;
              if (!text_integer(w[t], idx)) fail(Tokens::quoted(w[t]) + " is not a whole number");
              check_index(idx);
            }
          } else if (p.type.floating) {
            if (const std::string m = bad_float(w[t]); !m.empty()) fail(m);
            ++t;
          } else {
            long long v = 0;
            if (!text_integer(w[t], v)) fail(Tokens::quoted(w[t]) + " is not a whole number");
            ++t;
          }
        }
        if (t != w.size())
          fail(std::to_string(w.size()) + " values on the line, more than a " + Tokens::printable(el.name) + " element declares (" +
               std::to_string(t) + ")");
      } else {
        for (const PlyProperty& p : el.props) {
          if (!p.count.size) {
            if (b.size() - at < p.type.size) ends(i);
            at += p.type.size;
            continue;
          }
          if (b.size() - at < p.count.size) ends(i);
          const std::int64_t c = ply_int(b.data() + at, p.count, big_endian);
          at += p.count.size;
          if (c < 0 || static_cast<std::uint64_t>(c) > (b.size() - at) / p.type.size)
            throw InputError(origin + ": " + Tokens::printable(el.name) + " element " + std::to_string(i) + " declares a list of " +
                             std::to_string(c) + " values, more than the rest of the file holds (truncated?)");
          for (std::int64_t j = 0; j < c; ++j, at += p.type.size) {
            const std::int64_t idx = ply_int(b.data() + at, p.type, big_endian);
            if (faces && (idx < 0 || static_cast<std::uint64_t>(idx) >= vertices))
              throw InputError(origin + ": face " + std::to_string(i) + " refers to vertex " + std::to_string(idx) + ", but there are only " +
                               std::to_string(vertices));
          }
        }
      }
    }
  }
}

void check_off_header(std::string_view b, const std::string& origin) {
  if (b.empty()) throw InputError(origin + ": empty file");
  std::size_t pos = 0, line_no = 0;
  std::vector<std::string_view> w;
  auto next_line = [&] {  // the next line with words in w; false at the end of the file
    while (pos < b.size()) {
      std::size_t e = b.find('\n', pos);
      if (e == std::string_view::npos) e = b.size();
      w = words(b.substr(pos, e - pos));
      pos = e + 1;
      ++line_no;
      if (!w.empty()) return true;
    }
    return false;
  };
  auto fail = [&](const std::string& what) { throw InputError(origin + ":" + std::to_string(line_no) + ": " + what); };
  bool magic = false;
  while (!magic && next_line()) magic = w[0][0] != '#';
  if (!magic || w[0].find("OFF") == std::string_view::npos) throw InputError(origin + ": not an OFF file (no 'OFF' header)");
  for (std::string_view x : w)
    if (x[0] == '#') break;
    else if (x.find("BINARY") != std::string_view::npos)
      throw InputError(origin + ": binary OFF is not supported (save it as ASCII OFF, PLY or STL)");
  const std::string_view prefix = w[0].substr(0, w[0].find("OFF"));  // [ST][C][N]: texture, colours, normals
  const bool colours = prefix.find('C') != std::string_view::npos, normals = prefix.find('N') != std::string_view::npos;
  if (w.size() > 1 && w[1][0] != '#') fail("the vertex, face and edge counts belong on the line after '" + Tokens::printable(w[0]) + "'");
  std::uint64_t nv = 0, nf = 0, ne = 0;
  if (!next_line() || w.size() < 2 || !to_count(w[0], nv) || !to_count(w[1], nf))
    throw InputError(origin + ": OFF header lacks whole-number vertex and face counts");
  if (w.size() != 3 || !to_count(w[2], ne)) fail("the counts line must hold three whole numbers: vertices, faces and edges");
  const std::uint64_t body = b.size() - std::min(pos, b.size());
  // Each vertex needs at least "0 0 0\n" (6 bytes), each face at least "3 0 1 2\n" (8 bytes).
  if (nv > body / 6 || nf > body / 8 || nv * 6 + nf * 8 > body)
    throw InputError(origin + ": OFF header declares " + std::to_string(nv) + " vertices and " + std::to_string(nf) +
                     " faces, more than the file's " + std::to_string(body) + " remaining bytes can hold (truncated?)");

  // The body as OpenMesh reads it: a vertex line starts with its numbers (the rest of it is skipped); a
  // face is its vertex count and that many indices, followed by nothing unless the header says C(OFF).
  const std::size_t numbers = normals ? 6 : 3;
  for (std::uint64_t i = 0; i < nv; ++i) {
    if (!next_line())
      throw InputError(origin + ": the file ends after " + std::to_string(i) + " of " + std::to_string(nv) + " vertices (truncated?)");
    if (w.size() < numbers) fail(normals ? "a vertex needs six numbers (position and normal)" : "a vertex needs three coordinates");
    for (std::size_t k = 0; k < numbers; ++k)
      if (const std::string m = bad_float(w[k]); !m.empty()) fail(m);
  }
  for (std::uint64_t i = 0; i < nf; ++i) {
    if (!next_line())
      throw InputError(origin + ": the file ends after " + std::to_string(i) + " of " + std::to_string(nf) + " faces (truncated?)");
    long long k = 0;
    if (!text_integer(w[0], k) || k < 0) fail(Tokens::quoted(w[0]) + " is not a face's vertex count");
    if (static_cast<unsigned long long>(k) > w.size() - 1)
      fail("a face of " + std::to_string(k) + " vertices, but the line lists only " + std::to_string(w.size() - 1));
    for (std::size_t j = 1; j <= static_cast<std::size_t>(k); ++j) {
      long long idx = 0;
      if (!text_integer(w[j], idx)) fail(Tokens::quoted(w[j]) + " is not a vertex index");
      if (idx < 0 || static_cast<std::uint64_t>(idx) >= nv)
        fail("face refers to vertex " + std::to_string(idx) + ", but there are only " + std::to_string(nv));
    }
    if (!colours && w.size() > static_cast<std::size_t>(k) + 1)
      fail("more values than the face's " + std::to_string(k) + " vertex indices (face colours need a COFF header)");
  }
}

}  // namespace kx::detail

namespace kx {

void check_ply(std::string_view bytes, const std::string& origin) { detail::check_ply_header(bytes, origin); }

}  // namespace kx
