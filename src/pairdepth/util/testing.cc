#include "pairdepth/util/testing.h"

#include <sys/resource.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

#include "pairdepth/util/logging.h"
#include "pairdepth/util/process.h"

namespace fs = std::filesystem;

namespace pairdepth {

namespace {
long MinorFaults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}
}  // namespace

double PageFaultsPerMallocCycle(size_t bytes, int cycles) {
  const long before = MinorFaults();
  for (int c = 0; c < cycles; ++c) {
    volatile char* block = static_cast<volatile char*>(std::malloc(bytes));
    if (block == nullptr) return -1.0;
    for (size_t i = 0; i < bytes; i += 4096) block[i] = static_cast<char>(i);
    std::free(const_cast<char*>(block));
  }
  return static_cast<double>(MinorFaults() - before) / cycles;
}

bool MallocReplacedBySanitizer() {
#if defined(__SANITIZE_ADDRESS__)
  return true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  return true;
#else
  return false;
#endif
#else
  return false;
#endif
}

fs::path SourceDir() {
  if (const char* env = std::getenv("PAIRDEPTH_SOURCE_DIR"); env != nullptr && *env != '\0') {
    return env;
  }
  return PAIRDEPTH_SOURCE_DIR_DEFAULT;
}

fs::path TestDataDir() {
  if (const char* env = std::getenv("PAIRDEPTH_TEST_DATA"); env != nullptr && *env != '\0') {
    return env;
  }
  return SourceDir() / ".." / "shared" / "data" / "real";
}

void InitTestProcess() {
  InitProcess();
  SetProgressEnabled(false);
}

ScopedTempDir::ScopedTempDir() {
  std::random_device rd;
  for (int attempt = 0; attempt < 100; ++attempt) {
    const fs::path candidate =
        fs::temp_directory_path() /
        ("pairdepth-test-" + std::to_string(::getpid()) + "-" + std::to_string(rd() % 1000000));
    std::error_code ec;
    if (fs::create_directory(candidate, ec)) {
      path_ = candidate;
      return;
    }
  }
  throw std::runtime_error("cannot create a temporary folder");
}

ScopedTempDir::~ScopedTempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

void WriteTestFile(const fs::path& path, const std::string& content) {
  if (path.has_parent_path()) fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out << content;
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

std::string ReadFileBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

}  // namespace pairdepth
