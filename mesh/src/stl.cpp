// STL, binary and ASCII: parsed here, so every malformation gets a precise message and the parser can be
// fuzzed; a binary file is streamed, never held whole.
#include "parse.h"

#include "kx/core/assembly.h"
#include "text.h"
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

}  // namespace kx::detail
