#include "parse.h"

#include "kx/mesh/mesh.h"
#include "weld.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <sstream>
#include <unordered_map>

namespace kx::detail {
namespace {

// Largest triangle count taken from a binary STL header before checking it against the file size.
constexpr std::uint64_t kStlRecord = 50;

bool starts_with_solid(std::string_view b) {
  std::size_t i = 0;
  while (i < b.size() && (b[i] == ' ' || b[i] == '\t' || b[i] == '\r' || b[i] == '\n')) ++i;
  return b.substr(i, 5) == "solid";
}

// A cursor over text that tracks line numbers for messages.
class Tokens {
 public:
  Tokens(std::string_view s, const std::string& origin) : s_(s), origin_(origin) {}
  bool next(std::string_view& tok) {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) {
      if (s_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= s_.size()) return false;
    const std::size_t start = pos_;
    while (pos_ < s_.size() && !std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
    tok = s_.substr(start, pos_ - start);
    return true;
  }
  void skip_line() {
    while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
  }
  [[noreturn]] void fail(const std::string& what) const {
    throw InputError(origin_ + ":" + std::to_string(line_) + ": " + what);
  }
  void expect(std::string_view word) {
    std::string_view t;
    if (!next(t)) fail("file ends where '" + std::string(word) + "' was expected (truncated?)");
    if (t != word) fail("expected '" + std::string(word) + "', found '" + printable(t) + "'");
  }
  double number() {
    std::string_view t;
    if (!next(t)) fail("file ends where a number was expected (truncated?)");
    return to_double(t);
  }
  double to_double(std::string_view t) const {
    // strtod accepts nan/inf, which the part check then reports with the vertex that has them.
    std::string tmp(t);
    char* end = nullptr;
    const double v = std::strtod(tmp.c_str(), &end);
    if (end != tmp.c_str() + tmp.size() || tmp.empty()) fail(quoted(t) + " is not a number");
    return v;
  }
  /// t in quotes, unprintable bytes as '?', cut at 40 characters.
  static std::string quoted(std::string_view t) {
    std::string q(1, '\'');
    q += printable(t);
    q += '\'';
    return q;
  }
  static std::string printable(std::string_view t) {
    std::string out;
    for (char c : t.substr(0, 40)) out += (std::isprint(static_cast<unsigned char>(c)) ? c : '?');
    if (t.size() > 40) out += "...";
    return out;
  }

 private:
  std::string_view s_;
  const std::string& origin_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;
};

Soup parse_stl_ascii(std::string_view b, const std::string& origin) {
  Soup s;
  Tokens tk(b, origin);
  std::string_view t;
  tk.expect("solid");
  tk.skip_line();  // the solid's name
  bool ended = false;
  while (tk.next(t)) {
    if (t == "endsolid") {
      ended = true;
      tk.skip_line();
      continue;  // several solids in one file are one part
    }
    if (t == "solid") {
      ended = false;
      tk.skip_line();
      continue;
    }
    if (t != "facet") tk.fail("expected 'facet' or 'endsolid', found '" + Tokens::printable(t) + "'");
    tk.expect("normal");
    for (int k = 0; k < 3; ++k) tk.number();
    tk.expect("outer");
    tk.expect("loop");
    for (int v = 0; v < 3; ++v) {
      tk.expect("vertex");
      for (int k = 0; k < 3; ++k) s.V.push_back(tk.number());
      s.F.push_back(static_cast<std::int32_t>(s.V.size() / 3 - 1));
    }
    tk.expect("endloop");
    tk.expect("endfacet");
    if (s.F.size() / 3 >= static_cast<std::size_t>(INT32_MAX / 3)) tk.fail("too many triangles");
  }
  if (!ended) tk.fail("no 'endsolid': the file is truncated");
  return s;
}

// Binary STL records welded as they come: a soup of 9 doubles per triangle would cost more memory
// than the file itself.
class BinaryStl {
 public:
  explicit BinaryStl(std::uint64_t n) : weld_(static_cast<std::size_t>(n / 2 + 16)) {  // closed meshes: ~n/2 vertices
    s_.F.reserve(static_cast<std::size_t>(n) * 3);
  }
  void add(const char* records, std::size_t count) {
    for (std::size_t i = 0; i < count; ++i, records += kStlRecord) {
      float v[9];
      std::memcpy(v, records + 12, sizeof v);
      for (std::size_t k = 0; k < 3; ++k) s_.F.push_back(weld_.insert(v[3 * k], v[3 * k + 1], v[3 * k + 2]));
    }
  }
  Soup take() {
    s_.V.swap(weld_.points());
    return std::move(s_);
  }

 private:
  PointWelder weld_;
  Soup s_;
};

Soup parse_stl_binary(std::string_view b, std::uint64_t n) {
  BinaryStl st(n);
  st.add(b.data() + 84, static_cast<std::size_t>(n));
  return st.take();
}

}  // namespace

Soup parse_stl(std::string_view b, const std::string& origin) {
  if (b.empty()) throw InputError(origin + ": empty file");
  std::uint64_t n = 0;
  if (b.size() >= 84) {
    std::uint32_t n32;
    std::memcpy(&n32, b.data() + 80, 4);
    n = n32;
    if (84 + kStlRecord * n == b.size()) {
      if (n > static_cast<std::uint64_t>(INT32_MAX / 3)) throw InputError(origin + ": too many triangles (" + std::to_string(n) + ")");
      return parse_stl_binary(b, n);
    }
  }
  if (starts_with_solid(b) && b.find("facet") != std::string_view::npos) return parse_stl_ascii(b, origin);
  if (starts_with_solid(b) && b.size() < 84) return parse_stl_ascii(b, origin);  // e.g. "solid x\nendsolid"
  if (b.size() < 84) throw InputError(origin + ": " + std::to_string(b.size()) + " bytes is too short for an STL file");
  std::ostringstream m;
  const std::uint64_t need = 84 + kStlRecord * n;
  m << origin << ": binary STL header declares " << n << " triangles (" << need << " bytes) but the file has "
    << b.size() << " bytes";
  if (b.size() < need) m << " (truncated)";
  else m << " (triangle count does not match the size)";
  throw InputError(m.str());
}

Soup read_stl_file(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError(path + ": cannot open for reading (" + std::strerror(errno) + ")");
  struct Closer {
    std::FILE* f;
    ~Closer() { std::fclose(f); }
  } closer{f};
  std::string head(84, '\0');
  head.resize(std::fread(head.data(), 1, 84, f));
  std::fseek(f, 0, SEEK_END);
  const long size = std::ftell(f);
  if (head.size() == 84 && size > 0) {
    std::uint32_t n32;
    std::memcpy(&n32, head.data() + 80, 4);
    const std::uint64_t n = n32;
    if (84 + kStlRecord * n == static_cast<std::uint64_t>(size) && n <= static_cast<std::uint64_t>(INT32_MAX / 3)) {
      // Binary: streamed in chunks, so the file is never held whole.
      std::fseek(f, 84, SEEK_SET);
      BinaryStl st(n);
      constexpr std::size_t kChunk = 1 << 16;  // records per read
      std::vector<char> buf(kChunk * kStlRecord);
      for (std::uint64_t done = 0; done < n;) {
        const std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(kChunk, n - done));
        if (std::fread(buf.data(), kStlRecord, want, f) != want) throw InputError(path + ": read error or file truncated while reading");
        st.add(buf.data(), want);
        done += want;
      }
      return st.take();
    }
  }
  // Anything else (ASCII, or malformed) goes through the byte parser, which names the problem.
  std::string bytes;
  if (size > 0) {
    bytes.resize(static_cast<std::size_t>(size));
    std::fseek(f, 0, SEEK_SET);
    bytes.resize(std::fread(bytes.data(), 1, bytes.size(), f));
  }
  return parse_stl(bytes, path);
}

std::vector<ObjObject> parse_obj(std::string_view b, const std::string& origin) {
  if (b.empty()) throw InputError(origin + ": empty file");
  // First pass: does the file name objects with `o`? Then `g` is a material/smoothing group only.
  bool has_o = false;
  for (std::size_t pos = 0; pos < b.size();) {
    std::size_t e = b.find('\n', pos);
    if (e == std::string_view::npos) e = b.size();
    std::string_view line = b.substr(pos, e - pos);
    std::size_t i = 0;
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    if (line.size() > i + 1 && line[i] == 'o' && (line[i + 1] == ' ' || line[i + 1] == '\t')) {
      has_o = true;
      break;
    }
    pos = e + 1;
  }
  std::vector<double> verts;
  std::vector<ObjObject> objects(1);
  std::map<std::string, std::size_t> by_name;
  // Where each file vertex sits in an object: the object that used it last holds it in owner/local; the
  // others keep theirs in a map of their own, so memory follows the faces, not objects times vertices.
  std::vector<std::int32_t> owner, local;
  std::vector<std::unordered_map<std::int32_t, std::int32_t>> others(1);
  std::size_t cur = 0, line_no = 0;
  auto fail = [&](const std::string& what) -> void { throw InputError(origin + ":" + std::to_string(line_no) + ": " + what); };
  auto parse_num = [&](std::string_view t) {
    std::string tmp(t);
    char* end = nullptr;
    const double v = std::strtod(tmp.c_str(), &end);
    if (tmp.empty() || end != tmp.c_str() + tmp.size()) fail(Tokens::quoted(t) + " is not a number");
    return v;
  };
  std::vector<std::string_view> tok;
  for (std::size_t pos = 0; pos < b.size();) {
    std::size_t e = b.find('\n', pos);
    if (e == std::string_view::npos) e = b.size();
    std::string_view line = b.substr(pos, e - pos);
    pos = e + 1;
    ++line_no;
    if (const auto c = line.find('#'); c != std::string_view::npos) line = line.substr(0, c);
    tok.clear();
    for (std::size_t i = 0; i < line.size();) {
      while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
      const std::size_t s = i;
      while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
      if (i > s) tok.push_back(line.substr(s, i - s));
    }
    if (tok.empty()) continue;
    if (tok[0] == "v") {
      if (tok.size() < 4) fail("vertex needs three coordinates");
      for (int k = 1; k <= 3; ++k) verts.push_back(parse_num(tok[static_cast<std::size_t>(k)]));
    } else if (tok[0] == "f") {
      if (tok.size() < 4) fail("face needs at least three vertices");
      const long nv = static_cast<long>(verts.size() / 3);
      std::vector<std::int32_t> idx;
      for (std::size_t k = 1; k < tok.size(); ++k) {
        std::string_view t = tok[k].substr(0, tok[k].find('/'));
        long v = 0;
        auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
        if (ec != std::errc() || p != t.data() + t.size()) fail(Tokens::quoted(tok[k]) + " is not a vertex index");
        if (v < 0) v = nv + v + 1;  // relative index
        if (v < 1 || v > nv) fail("face refers to vertex " + std::string(t) + ", but only " + std::to_string(nv) + " are defined so far");
        const auto g = static_cast<std::size_t>(v - 1);
        const auto me = static_cast<std::int32_t>(cur);
        if (owner.size() < static_cast<std::size_t>(nv)) {
          owner.resize(static_cast<std::size_t>(nv), -1);
          local.resize(static_cast<std::size_t>(nv), -1);
        }
        if (owner[g] != me) {
          auto& mine = others[cur];
          std::int32_t li;
          if (auto it = mine.find(static_cast<std::int32_t>(g)); it != mine.end()) {
            li = it->second;
            mine.erase(it);
          } else {
            li = static_cast<std::int32_t>(objects[cur].soup.V.size() / 3);
            for (int c = 0; c < 3; ++c) objects[cur].soup.V.push_back(verts[g * 3 + static_cast<std::size_t>(c)]);
          }
          if (owner[g] >= 0) others[static_cast<std::size_t>(owner[g])].emplace(static_cast<std::int32_t>(g), local[g]);
          owner[g] = me;
          local[g] = li;
        }
        idx.push_back(local[g]);
      }
      for (std::size_t k = 2; k < idx.size(); ++k) {
        objects[cur].soup.F.push_back(idx[0]);
        objects[cur].soup.F.push_back(idx[k - 1]);
        objects[cur].soup.F.push_back(idx[k]);
      }
    } else if ((tok[0] == "o" && has_o) || (tok[0] == "g" && !has_o)) {
      std::string name;
      for (std::size_t k = 1; k < tok.size(); ++k) {
        if (k > 1) name += ' ';
        name.append(tok[k].data(), tok[k].size());
      }
      if (name.empty()) name = "unnamed";
      auto [it, inserted] = by_name.emplace(name, objects.size());
      if (inserted) {
        objects.push_back({name, {}});
        others.emplace_back();
      }
      cur = it->second;  // a repeated name continues the same object
    }
  }
  std::vector<ObjObject> out;
  for (auto& o : objects)
    if (!o.soup.F.empty()) out.push_back(std::move(o));
  if (out.empty()) throw InputError(origin + ": no faces");
  return out;
}

namespace {

std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> w;
  for (std::size_t i = 0; i < line.size();) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    const std::size_t s = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i > s) w.push_back(line.substr(s, i - s));
  }
  return w;
}

bool to_count(std::string_view t, std::uint64_t& n) {
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), n);
  return ec == std::errc() && p == t.data() + t.size();
}

// Numbers as OpenMesh's stream extraction reads them from PLY and OFF text: whole numbers for counts and
// indices, and coordinates into a float (so nan, inf and values beyond float range fail there).
bool text_integer(std::string_view t, long long& v) {
  if (t.size() > 1 && t[0] == '+' && t[1] != '-') t.remove_prefix(1);
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  return ec == std::errc() && p == t.data() + t.size();
}

std::string bad_float(std::string_view t) {
  std::string_view u = t;
  if (u.size() > 1 && u[0] == '+' && u[1] != '-') u.remove_prefix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(u.data(), u.data() + u.size(), v);
  if (p != u.data() + u.size() || (ec != std::errc() && ec != std::errc::result_out_of_range)) return Tokens::quoted(t) + " is not a number";
  if (ec != std::errc() || !std::isfinite(v) || std::abs(v) > static_cast<double>(std::numeric_limits<float>::max()))
    return Tokens::quoted(t) + " is not a finite number in float range";
  return {};
}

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
