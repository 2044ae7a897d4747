// The STEP reader child's answer through its pipe: a tag ('A' assembly, 'E' bad input, 'M' out of memory,
// 'X' internal), the body's length (8 bytes, host order), the body. Written by the module's entry
// (step.cpp) and by the reader program when it cannot load the module (step_child_main.cpp).
#pragma once

#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <string>

namespace kx::detail {

inline void write_answer(int fd, char tag, const std::string& body) {
  std::string msg(1, tag);
  const std::uint64_t n = body.size();
  msg.append(reinterpret_cast<const char*>(&n), 8).append(body);
  for (std::size_t at = 0; at < msg.size();) {
    const ssize_t w = ::write(fd, msg.data() + at, msg.size() - at);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return;
    at += static_cast<std::size_t>(w);
  }
}

}  // namespace kx::detail
