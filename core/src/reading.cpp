// The file checks every reader shares (reading.h): no OpenMesh or OpenCASCADE here, so the fuzzers link it alone.
#include "kx/core/reading.h"

#include "kx/core/errors.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <system_error>

namespace fs = std::filesystem;

namespace kx {

std::string lower_ext(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

[[noreturn]] void missing(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (fs::is_symlink(fs::symlink_status(path, ec)))
    throw InputError(path + ": dangling symbolic link (its target '" + fs::read_symlink(path, ec).string() + "' does not exist)");
  throw InputError(path + ": " + what);
}

void require_regular_file(const std::string& path, const std::string& kind) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec && ec != std::errc::no_such_file_or_directory && ec != std::errc::not_a_directory)
    throw InputError(path + ": cannot access (" + ec.message() + ")");
  if (!fs::exists(st)) missing(path, "no such file");
  if (fs::is_directory(st)) throw InputError(path + ": is a folder, not " + kind);
  if (!fs::is_regular_file(st)) throw InputError(path + ": not a regular file (a pipe, socket or device)");
}

std::string read_bytes(const std::string& path, const std::string& kind) {
  require_regular_file(path, kind);
  std::error_code ec;
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError(path + ": cannot open for reading (" + std::strerror(errno) + ")");
  std::string s;
  char chunk[1 << 16];
  const auto size = fs::file_size(path, ec);
  if (!ec) s.reserve(static_cast<std::size_t>(size));
  for (std::size_t got; (got = std::fread(chunk, 1, sizeof chunk, f)) > 0;) s.append(chunk, got);
  const bool bad = std::ferror(f) != 0;
  std::fclose(f);
  if (bad) throw InputError(path + ": read error (" + std::strerror(errno) + ")");
  return s;
}

}  // namespace kx
