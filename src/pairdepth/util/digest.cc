#include "pairdepth/util/digest.h"

#include <algorithm>
#include <cstdio>
#include <vector>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"

namespace fs = std::filesystem;

namespace pairdepth {

void Fnv1a64::Update(const void* data, size_t size) {
  const auto* bytes = static_cast<const uint8_t*>(data);
  uint64_t hash = hash_;
  for (size_t i = 0; i < size; ++i) {
    hash ^= bytes[i];
    hash *= 1099511628211ull;
  }
  hash_ = hash;
}

std::string Fnv1a64::Hex() const {
  char text[17];
  std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(hash_));
  return text;
}

std::string Fnv1a64Hex(const std::string& bytes) {
  Fnv1a64 hash;
  hash.Update(bytes);
  return hash.Hex();
}

std::string DigestFolder(
    const fs::path& root, const std::function<bool(const std::string&)>& keep,
    const std::function<std::string(const std::string&, std::string)>& transform) {
  std::error_code ec;
  if (!fs::is_directory(root, ec)) THROW_INPUT_ERROR << root.string() << ": no such folder";
  std::vector<std::string> files;
  for (auto it = fs::recursive_directory_iterator(root, ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    const std::string relative = fs::relative(it->path(), root, ec).generic_string();
    if (keep(relative)) files.push_back(relative);
  }
  if (ec) THROW_INPUT_ERROR << root.string() << ": cannot list the folder (" << ec.message() << ")";
  std::sort(files.begin(), files.end());
  Fnv1a64 hash;
  for (const std::string& relative : files) {
    std::string bytes = ReadTextFile(root / relative, size_t{4} << 30);
    if (transform) bytes = transform(relative, std::move(bytes));
    hash.Update(relative);
    const uint64_t size = bytes.size();
    hash.Update(&size, sizeof size);
    hash.Update(bytes);
  }
  return hash.Hex();
}

}  // namespace pairdepth
