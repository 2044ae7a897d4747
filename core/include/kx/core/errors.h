// The library's error types. Each maps to one exit code of CLI.md; the message names the file (and part)
// and says what is wrong.
#pragma once

#include <stdexcept>

namespace kx {

/// Bad input: the message names the file (and part) and says what is wrong. Maps to exit code 1.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Bad usage of the library or CLI (invalid option value). Maps to exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Could not run (no OpenCL device when one was demanded, a full disk, out of memory, internal failure).
/// Maps to exit code 3.
class RuntimeFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace kx
