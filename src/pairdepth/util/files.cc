#include "pairdepth/util/files.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "pairdepth/util/check.h"
#include "pairdepth/util/json.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

std::string UniqueSuffix() {
  static thread_local std::mt19937_64 rng(std::random_device{}() ^
                                          static_cast<uint64_t>(::getpid()));
  std::ostringstream out;
  out << ::getpid() << "-" << std::hex << (rng() & 0xffffffu);
  return out.str();
}

}  // namespace

std::string ReadTextFile(const fs::path& path, size_t max_bytes) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    THROW_INPUT_ERROR << path.string() << ": file does not exist";
  }
  if (fs::is_directory(path, ec)) {
    THROW_INPUT_ERROR << path.string() << ": is a folder, expected a file";
  }
  const auto size = fs::file_size(path, ec);
  if (!ec && size > max_bytes) {
    THROW_INPUT_ERROR << path.string() << ": file is " << size << " bytes, more than the "
                      << max_bytes << " allowed";
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    THROW_INPUT_ERROR << path.string() << ": cannot open file (" << std::strerror(errno) << ")";
  }
  std::ostringstream content;
  content << in.rdbuf();
  if (in.bad()) {
    THROW_INPUT_ERROR << path.string() << ": read error";
  }
  return content.str();
}

void CheckOutputPathFree(const fs::path& path, bool force) {
  std::error_code ec;
  if (fs::exists(path, ec) && !force) {
    THROW_INPUT_ERROR << path.string() << " already exists; pass --force to replace it";
  }
}

void WriteFileAtomic(const fs::path& path, const std::string& content, bool overwrite, bool sync) {
  CheckOutputPathFree(path, overwrite);
  const fs::path parent = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(parent, ec)) {
    THROW_INPUT_ERROR << path.string() << ": folder " << parent.string() << " does not exist";
  }
  const fs::path temp = parent / ("." + path.filename().string() + ".tmp-" + UniqueSuffix());
  {
    std::FILE* file = std::fopen(temp.c_str(), "wb");
    if (file == nullptr) {
      THROW_INPUT_ERROR << path.string() << ": cannot write (" << std::strerror(errno) << ")";
    }
    const size_t written = std::fwrite(content.data(), 1, content.size(), file);
    const bool flushed = std::fflush(file) == 0 && (!sync || ::fsync(::fileno(file)) == 0);
    const bool closed = std::fclose(file) == 0;
    if (written != content.size() || !flushed || !closed) {
      fs::remove(temp, ec);
      THROW_INPUT_ERROR << path.string() << ": write failed (disk full?)";
    }
  }
  fs::rename(temp, path, ec);
  if (ec) {
    fs::remove(temp, ec);
    THROW_INPUT_ERROR << path.string() << ": cannot move the finished file into place ("
                      << ec.message() << ")";
  }
}

StagedDirectory::StagedDirectory(fs::path final_path, bool force)
    : final_path_(std::move(final_path)), force_(force) {
  if (final_path_.filename().empty()) final_path_ = final_path_.parent_path();
  CheckOutputPathFree(final_path_, force_);
  std::error_code ec;
  if (fs::exists(final_path_, ec) && !fs::is_directory(final_path_, ec)) {
    THROW_INPUT_ERROR << final_path_.string() << " exists and is not a folder";
  }
  const fs::path parent = final_path_.has_parent_path() ? final_path_.parent_path() : fs::path(".");
  fs::create_directories(parent, ec);
  if (ec) {
    THROW_INPUT_ERROR << parent.string() << ": cannot create folder (" << ec.message() << ")";
  }
  staging_path_ = parent / ("." + final_path_.filename().string() + ".partial-" + UniqueSuffix());
  fs::create_directory(staging_path_, ec);
  if (ec) {
    THROW_INPUT_ERROR << staging_path_.string() << ": cannot create folder (" << ec.message()
                      << ")";
  }
}

StagedDirectory::~StagedDirectory() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_path_, ec);
  }
}

void StagedDirectory::Commit() {
  THROW_CHECK(!committed_);
  std::error_code ec;
  fs::path backup;
  if (fs::exists(final_path_, ec)) {
    if (!force_) {  // Someone created it while we were working.
      THROW_INPUT_ERROR << final_path_.string() << " already exists; pass --force to replace it";
    }
    // Move the old folder aside first so that a failed rename can put it back.
    backup = final_path_.parent_path() /
             ("." + final_path_.filename().string() + ".old-" + UniqueSuffix());
    fs::rename(final_path_, backup, ec);
    if (ec) {
      THROW_INPUT_ERROR << final_path_.string() << ": cannot replace (" << ec.message() << ")";
    }
  }
  fs::rename(staging_path_, final_path_, ec);
  if (ec) {
    // Put the old folder back, keeping `ec` for the message (it says why the move failed).
    std::error_code restore_ec;
    if (!backup.empty()) fs::rename(backup, final_path_, restore_ec);
    THROW_INPUT_ERROR << final_path_.string() << ": cannot move the finished folder into place ("
                      << ec.message() << ")";
  }
  committed_ = true;
  if (!backup.empty()) fs::remove_all(backup, ec);
}

fs::path ResumableDirectory::PartialPath(const fs::path& final_path) {
  fs::path partial = final_path;
  partial += ".partial";
  return partial;
}

Leftover ResumableDirectory::Inspect(const fs::path& final_path, const Json& key,
                                     const std::string& key_file) {
  const fs::path partial = PartialPath(final_path);
  std::error_code ec;
  if (!fs::exists(partial, ec)) return Leftover::kNone;
  if (fs::is_directory(partial, ec) && fs::is_empty(partial, ec)) return Leftover::kNone;
  if (!fs::is_regular_file(partial / key_file, ec)) return Leftover::kNoKey;
  try {
    return ReadJsonFile(partial / key_file) == key ? Leftover::kSameKey : Leftover::kOtherKey;
  } catch (const InputError&) {
    return Leftover::kNoKey;  // unreadable: not a key this class wrote
  }
}

ResumableDirectory::ResumableDirectory(fs::path final_path, Json key,
                                       ResumableDirectoryOptions options)
    : final_path_(std::move(final_path)), key_(std::move(key)), options_(std::move(options)) {
  if (final_path_.filename().empty()) final_path_ = final_path_.parent_path();
  partial_path_ = PartialPath(final_path_);
  CheckOutputPathFree(final_path_, options_.force);
  const Leftover leftover = Inspect(final_path_, key_, options_.key_file);
  const bool explicit_mode = options_.policy == ResumePolicy::kExplicit;
  bool discard = false;
  if (explicit_mode && options_.resume) {
    if (leftover == Leftover::kNone) {
      THROW_INPUT_ERROR << "--resume: no unfinished run at " << partial_path_.string();
    }
    if (leftover == Leftover::kOtherKey) {
      THROW_INPUT_ERROR << partial_path_.string() << " " << options_.other_key_refusal;
    }
    if (leftover == Leftover::kNoKey) {
      THROW_INPUT_ERROR << partial_path_.string() << " " << options_.unfinished_refusal;
    }
    resumed_ = true;
  } else if (explicit_mode) {
    if (leftover != Leftover::kNone && !options_.force) {
      THROW_INPUT_ERROR << partial_path_.string() << " " << options_.unfinished_refusal;
    }
    discard = true;
  } else if (options_.policy == ResumePolicy::kAutomatic) {
    resumed_ = leftover == Leftover::kSameKey;
    if (leftover == Leftover::kNoKey || leftover == Leftover::kOtherKey) {
      if (!options_.force) {
        THROW_INPUT_ERROR << partial_path_.string() << " " << options_.other_key_refusal;
      }
      discard = true;
    }
  } else {
    discard = true;  // kRestart
  }
  std::error_code ec;
  // An empty leftover counts as none (Inspect): remove it as well.
  if (!resumed_ && (discard || leftover == Leftover::kNone)) fs::remove_all(partial_path_, ec);
  if (!resumed_) Create();
}

void ResumableDirectory::Create() const {
  // The folder appears with its key or not at all: a kill in between leaves only
  // "<partial>.new", ours, removed here next time.
  fs::path fresh = partial_path_;
  fresh += ".new";
  std::error_code ec;
  fs::remove_all(fresh, ec);
  const fs::path key_path = fresh / options_.key_file;
  fs::create_directories(key_path.parent_path(), ec);
  if (ec) {
    THROW_INPUT_ERROR << fresh.string() << ": cannot create folder (" << ec.message() << ")";
  }
  WriteJsonFile(key_path, key_, true);
  fs::rename(fresh, partial_path_, ec);
  if (ec) {
    THROW_INPUT_ERROR << "cannot move " << fresh.string() << " to " << partial_path_.string()
                      << ": " << ec.message();
  }
}

ResumableDirectory::~ResumableDirectory() {
  if (!committed_ && options_.policy == ResumePolicy::kRestart) {
    std::error_code ec;
    fs::remove_all(partial_path_, ec);
  }
}

void ResumableDirectory::Commit() {
  THROW_CHECK(!committed_);
  std::error_code ec;
  fs::remove(partial_path_ / options_.key_file, ec);
  CheckOutputPathFree(final_path_, options_.force);  // someone made it while we worked
  if (fs::exists(final_path_, ec)) fs::remove_all(final_path_, ec);
  fs::rename(partial_path_, final_path_, ec);
  if (ec) {
    THROW_INPUT_ERROR << "cannot move " << partial_path_.string() << " to " << final_path_.string()
                      << ": " << ec.message();
  }
  committed_ = true;
}

}  // namespace pairdepth
