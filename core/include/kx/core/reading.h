// Reading inputs: the file checks every reader shares (mesh, point-cloud and STEP readers).
#pragma once

#include <filesystem>
#include <string>

namespace kx {

/// The extension, lower case, with its dot ("" when none).
std::string lower_ext(const std::filesystem::path& p);

/// Throws InputError for a path that does not exist: "<path>: <what>", or, for a dangling symbolic link,
/// a message naming its target.
[[noreturn]] void missing(const std::string& path, const std::string& what);

/// Only a regular file (or a link to one) is read: a folder, pipe or device would block or never end.
/// Throws InputError otherwise; `kind` names what a folder is not ("a mesh file", "a point-cloud file").
void require_regular_file(const std::string& path, const std::string& kind);

/// A regular file's bytes, whole (require_regular_file first). Throws InputError on I/O failure.
std::string read_bytes(const std::string& path, const std::string& kind);

}  // namespace kx
