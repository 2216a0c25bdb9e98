#pragma once
// Content digests: FNV-1a 64-bit (not cryptographic; for telling outputs apart and checking
// that a run reproduces another), over bytes or over the files of a folder.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>

namespace pairdepth {

class Fnv1a64 {
 public:
  void Update(const void* data, size_t size);
  void Update(const std::string& bytes) { Update(bytes.data(), bytes.size()); }
  uint64_t value() const { return hash_; }
  // 16 lower-case hex digits.
  std::string Hex() const;

 private:
  uint64_t hash_ = 14695981039346656037ull;
};

// The FNV-1a 64-bit hash of `bytes` as 16 lower-case hex digits.
std::string Fnv1a64Hex(const std::string& bytes);

// The digest of the regular files under `root` for which `keep(relative path)` is true, in
// the order of their relative paths (generic form), each file's relative path and bytes
// hashed; `transform` may replace a file's bytes before hashing (e.g. drop the timings of a
// JSON file). Missing root: InputError.
std::string DigestFolder(
    const std::filesystem::path& root, const std::function<bool(const std::string& relative)>& keep,
    const std::function<std::string(const std::string& relative, std::string bytes)>& transform =
        nullptr);

}  // namespace pairdepth
