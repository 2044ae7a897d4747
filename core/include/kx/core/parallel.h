// One parallel-for for the whole library. Work items are handed out one at a time from a shared counter
// (dynamic scheduling), the calling thread takes part, and:
// - an exception thrown by an item stops the handing out, and the exception of the lowest-numbered item
//   that threw is rethrown in the caller once every thread has stopped (never std::terminate);
// - a thread that cannot be started (a process or address-space limit) leaves the work to the others:
//   with none started, the caller does it all.
#pragma once

#include <cstddef>
#include <functional>

namespace kx {

/// Threads parallel_for uses at most: the cores this process may run on.
std::size_t hardware_threads();

/// Calls fn(i) for every i in [0, n), on up to `threads` threads (0: hardware_threads()), the caller's
/// included. fn must be safe to call concurrently for different i.
void parallel_for(std::size_t n, const std::function<void(std::size_t)>& fn, std::size_t threads = 0);

/// Splits [0, n) into at most `chunks` contiguous ranges of nearly equal length (0: hardware_threads())
/// and calls fn(lo, hi) for each, through parallel_for.
void parallel_ranges(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn, std::size_t chunks = 0);

}  // namespace kx
