#pragma once
// Test helpers (linked into tests only, as pairdepth_testing).

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <utility>

#include "pairdepth/util/check.h"

namespace pairdepth {

// The real-data folder: $PAIRDEPTH_TEST_DATA if set, else <source>/../shared/data/real.
// Tests must not need it; use PAIRDEPTH_TEST_DATA_OR_SKIP.
std::filesystem::path TestDataDir();

// The repository root (for files shipped in the repo, e.g. data/samples/).
std::filesystem::path SourceDir();

// A fresh empty folder under the system temp dir, removed with its contents on destruction.
class ScopedTempDir {
 public:
  ScopedTempDir();
  ~ScopedTempDir();
  ScopedTempDir(const ScopedTempDir&) = delete;
  ScopedTempDir& operator=(const ScopedTempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// Writes `content` to `path` (creating parent folders); for building fixtures.
void WriteTestFile(const std::filesystem::path& path, const std::string& content);

// The whole file as bytes ("" if it cannot be read).
std::string ReadFileBytes(const std::filesystem::path& path);

// Allocates a block of `bytes`, touches every 4 KiB page and frees it, `cycles` times;
// returns the minor page faults per cycle (-1 if an allocation failed). About bytes / 4096
// when the allocator hands freed large blocks back to the kernel (glibc's default above
// 32 MiB), about 0 after RetainFreedMemory (util/memory.h).
double PageFaultsPerMallocCycle(size_t bytes, int cycles);

// True when AddressSanitizer replaced malloc (glibc's thresholds then do not apply).
bool MallocReplacedBySanitizer();

// The process set-up of a test of code the CLI runs (util/process.h): InitProcess's
// defaults (freed memory kept, glog off stderr) as `pairdepth` makes them, progress bars off.
void InitTestProcess();

inline bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// Runs `fn`, expects an exception of type E and returns its message; records a test
// failure and returns "" when nothing or something else is thrown.
template <typename E, typename Fn>
std::string ErrorMessage(Fn&& fn) {
  try {
    fn();
  } catch (const E& error) {
    return error.what();
  } catch (const std::exception& error) {
    ADD_FAILURE() << "expected another exception type, got: " << error.what();
    return "";
  }
  ADD_FAILURE() << "expected an exception, nothing was thrown";
  return "";
}

// The message of the InputError (bad user input) that `fn` throws.
template <typename Fn>
std::string InputErrorMessage(Fn&& fn) {
  return ErrorMessage<InputError>(std::forward<Fn>(fn));
}

// The message of the CheckError (broken precondition) that `fn` throws.
template <typename Fn>
std::string CheckErrorMessage(Fn&& fn) {
  return ErrorMessage<CheckError>(std::forward<Fn>(fn));
}

}  // namespace pairdepth

// Declares `var` as TestDataDir()/relative, or skips the test with a message if absent.
#define PAIRDEPTH_TEST_DATA_OR_SKIP(var, relative)                                        \
  const std::filesystem::path var = ::pairdepth::TestDataDir() / (relative);              \
  if (!std::filesystem::exists(var)) {                                                    \
    GTEST_SKIP() << "real test data " << var.string()                                     \
                 << " not found; set PAIRDEPTH_TEST_DATA to the shared/data/real folder"; \
  }
