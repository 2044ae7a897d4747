// kx_step_reader: the STEP reader's child process, started by step_reader.cpp with fork and exec.
//
// A process forked from a threaded one inherits every lock that another of its threads held at the fork
// (the C library's exit-handler list while the OpenCL driver loads, the dynamic loader's lock), and
// OpenCASCADE takes some of them at once: its first message registers an exit handler. A fresh program
// image holds none. This one loads the module (libkx_step.so), runs its entry on the file and writes the
// answer to the inherited pipe, then ends without running OpenCASCADE's exit handlers.
//
// Usage (internal): kx_step_reader MODULE FD PATH UNITS TOLERANCE THREADS
#include "step_answer.h"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

namespace {

using StepChildFn = int (*)(int fd, const char* path, const char* units, double tolerance, unsigned threads);

}  // namespace

int main(int argc, char** argv) {
  if (argc != 7) return 2;
  char* end = nullptr;
  const long fd = std::strtol(argv[2], &end, 10);
  if (*end || fd < 0) return 2;
  void* h = ::dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  const auto fn = h ? reinterpret_cast<StepChildFn>(::dlsym(h, "kx_step_child_read")) : nullptr;
  if (!fn) {
    const char* e = ::dlerror();
    kx::detail::write_answer(static_cast<int>(fd), 'X', std::string("cannot load the STEP reader (") + argv[1] + "): " + (e ? e : "no kx_step_child_read"));
    ::_exit(0);
  }
  const double tolerance = std::strtod(argv[5], nullptr);
  const auto threads = static_cast<unsigned>(std::strtoul(argv[6], nullptr, 10));
  ::_exit(fn(static_cast<int>(fd), argv[3], argv[4], tolerance, threads));
}
