// Text scanning shared by the readers of text formats (STL, PLY, OFF): a cursor that tracks line numbers
// for messages, and number checks as the formats' own readers take numbers.
#pragma once

#include "kx/core/errors.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace kx::detail {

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

inline std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> w;
  for (std::size_t i = 0; i < line.size();) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    const std::size_t s = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i > s) w.push_back(line.substr(s, i - s));
  }
  return w;
}

inline bool to_count(std::string_view t, std::uint64_t& n) {
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), n);
  return ec == std::errc() && p == t.data() + t.size();
}

// Numbers as OpenMesh's stream extraction reads them from PLY and OFF text: whole numbers for counts and
// indices, and coordinates into a float (so nan, inf and values beyond float range fail there).
inline bool text_integer(std::string_view t, long long& v) {
  if (t.size() > 1 && t[0] == '+' && t[1] != '-') t.remove_prefix(1);
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  return ec == std::errc() && p == t.data() + t.size();
}

inline std::string bad_float(std::string_view t) {
  std::string_view u = t;
  if (u.size() > 1 && u[0] == '+' && u[1] != '-') u.remove_prefix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(u.data(), u.data() + u.size(), v);
  if (p != u.data() + u.size() || (ec != std::errc() && ec != std::errc::result_out_of_range)) return Tokens::quoted(t) + " is not a number";
  if (ec != std::errc() || !std::isfinite(v) || std::abs(v) > static_cast<double>(std::numeric_limits<float>::max()))
    return Tokens::quoted(t) + " is not a finite number in float range";
  return {};
}

}  // namespace kx::detail
