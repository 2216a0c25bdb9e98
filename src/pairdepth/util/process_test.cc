// InitProcess: the logging level and progress output, the pool's threads, freed memory kept,
// glog's lines off stderr (Ceres's solver would print them), and a bad level refused.

#include "pairdepth/util/process.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

TEST(InitProcess, SetsLoggingThreadsAllocatorAndGlog) {
  ProcessOptions options;
  options.log_level = "debug";
  options.quiet = true;  // raises the level to warn and silences progress bars
  options.threads = 1;
  InitProcess(options);
  EXPECT_EQ(spdlog::get_level(), spdlog::level::warn);
  EXPECT_FALSE(ProgressEnabled());
  EXPECT_EQ(GetNumThreads(), 1);

  // glog (Ceres's logger) goes to spdlog's debug level: nothing on stderr.
  ::testing::internal::CaptureStderr();
  LOG(WARNING) << "a Ceres-style warning";
  LOG(ERROR) << "a Ceres-style error";
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");

#if defined(__GLIBC__)
  if (!MallocReplacedBySanitizer()) {
    constexpr size_t kBytes = 48u << 20;  // above glibc's largest adaptive threshold
    PageFaultsPerMallocCycle(kBytes, 1);
    const double faults = PageFaultsPerMallocCycle(kBytes, 5);
    ASSERT_GE(faults, 0.0) << "allocation failed";
    EXPECT_LT(faults, 100.0) << "InitProcess should keep freed memory (RetainFreedMemory)";
  }
#endif

  // A later call replaces the level and the threads.
  options.log_level = "info";
  options.quiet = false;
  options.threads = 2;
  InitProcess(options);
  EXPECT_EQ(spdlog::get_level(), spdlog::level::info);
  EXPECT_TRUE(ProgressEnabled());
  EXPECT_EQ(GetNumThreads(), 2);

  options.log_level = "loud";
  EXPECT_TRUE(Contains(InputErrorMessage([&] { InitProcess(options); }), "unknown level 'loud'"));
}

}  // namespace
}  // namespace pairdepth
