// Writing outputs: whole files or nothing, and file names made safe from untrusted names.
#pragma once

#include <string>

namespace kx {

/// Writes `content` to `path` atomically: a temporary file beside it (".kinex-tmp-..."), flushed to disk,
/// then renamed; on failure nothing is left. Throws as throw_write_error says.
void write_file_atomic(const std::string& path, const std::string& content);

/// Writes `content` to `path` (created or truncated) and flushes it to disk: 0, or the errno of the step that
/// failed, the file then removed; `opened` (when given) says whether the file could be created at all.
/// write_file_atomic's first half, for writers that rename several files.
int write_whole_file(const std::string& path, const std::string& content, bool* opened = nullptr);

/// Throws the exception for an output that could not be written (`what` says which step, err is errno):
/// RuntimeFailure (exit 3) when the disk is full or failing ("no space left on device"), InputError
/// (exit 1) for a folder or file that cannot be written (permissions, a read-only or missing folder).
/// The message names the path.
[[noreturn]] void throw_write_error(const std::string& path, const std::string& what, int err);

/// A file name made of [A-Za-z0-9._-] only for an untrusted name: every other byte becomes '_', a
/// leading '.' or '-' and a trailing '.' become '_', an empty name "_", a Windows device name (CON, NUL, COM1...)
/// gets a leading '_'; at most 100 characters.
std::string safe_file_name(const std::string& name);

}  // namespace kx
