// core/: the parallel-for and the output writers.
#include "kx/core/errors.h"
#include "kx/core/files.h"
#include "kx/core/parallel.h"
#include "testutil.h"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <cerrno>
#include <filesystem>
#include <stdexcept>
#include <thread>
#include <vector>

TEST(ParallelFor, EveryItemOnceOnSeveralThreads) {
  const std::size_t n = 100000;
  std::vector<std::atomic<int>> seen(n);
  std::mutex m;
  std::set<std::thread::id> threads;
  kx::parallel_for(n, [&](std::size_t i) {
    seen[i].fetch_add(1);
    if (i % 1000 == 0) {
      std::lock_guard<std::mutex> lock(m);
      threads.insert(std::this_thread::get_id());
    }
  }, 4);
  for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(seen[i].load(), 1) << i;
  EXPECT_GE(threads.size(), 1u);
  EXPECT_LE(threads.size(), 4u);
}

TEST(ParallelFor, TheLowestFailingItemsExceptionReachesTheCaller) {
  for (int run = 0; run < 20; ++run) {
    try {
      kx::parallel_for(64, [](std::size_t i) {
        if (i == 7 || i == 40) throw kx::InputError("item " + std::to_string(i));
      }, 4);
      FAIL() << "no exception";
    } catch (const kx::InputError& e) {
      EXPECT_STREQ(e.what(), "item 7");
    }
  }
}

TEST(ParallelFor, RangesCoverExactlyOnce) {
  for (std::size_t n : {0u, 1u, 5u, 1001u}) {
    std::vector<int> seen(n, 0);
    kx::parallel_ranges(n, [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i) ++seen[i];
    }, 3);
    for (std::size_t i = 0; i < n; ++i) EXPECT_EQ(seen[i], 1) << n << " " << i;
  }
}

TEST(WriteFiles, ErrorsMapToExitCodesAndNameThePath) {
  EXPECT_THROW(kx::throw_write_error("/x/m.json", "write failed", ENOSPC), kx::RuntimeFailure);
  EXPECT_THROW(kx::throw_write_error("/x/m.json", "write failed", EDQUOT), kx::RuntimeFailure);
  EXPECT_THROW(kx::throw_write_error("/x/m.json", "cannot write", EACCES), kx::InputError);
  try {
    kx::throw_write_error("/x/m.json", "write failed", ENOSPC);
  } catch (const kx::RuntimeFailure& e) {
    EXPECT_STREQ(e.what(), "/x/m.json: write failed: no space left on device");
  }
  kxt::TempDir d;
  kx::write_file_atomic(d.file("a.txt"), "hello");
  EXPECT_EQ(kxt::read_text(d.file("a.txt")), "hello");
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(d.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1u) << "a temporary is left";
  EXPECT_THROW(kx::write_file_atomic(d.file("missing/a.txt"), "x"), kx::InputError);
}
