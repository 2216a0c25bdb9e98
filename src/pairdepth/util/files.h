#pragma once
// File-system helpers. Every output of pairdepth goes through these so that a killed run
// never leaves a half-written file or folder under the final name, and nothing that
// exists is replaced unless the user passed --force.

#include <filesystem>
#include <string>

#include "pairdepth/util/json.h"

namespace pairdepth {

// Reads a whole file. Throws InputError "<path>: cannot read file (...)" when missing or
// unreadable. `max_bytes` guards against accidentally slurping a huge file.
std::string ReadTextFile(const std::filesystem::path& path, size_t max_bytes = 256u << 20);

// Writes `content` to `path` atomically: to a temporary name in the same folder, flushed,
// then renamed over `path`. Throws InputError if `path` exists and !overwrite.
// The rename alone protects against a killed process; `sync` also fsyncs the data before
// the rename (power loss). Bulk writes (thousands of frame PNGs) pass sync = false: an
// fsync per frame costs more than the encoding.
void WriteFileAtomic(const std::filesystem::path& path, const std::string& content, bool overwrite,
                     bool sync = true);

// Throws InputError "<path> already exists; pass --force to replace it" when the path exists
// and !force. Used by commands before any work starts, so they fail fast.
void CheckOutputPathFree(const std::filesystem::path& path, bool force);

// Builds an output folder under a temporary sibling name ("<name>.partial-<pid>") and moves
// it into place on Commit(). If the object is destroyed without Commit() (an exception, a
// failed stage), the temporary folder is removed, so the final name never holds a partial
// result. With force, an existing folder at the final name is replaced only at Commit().
class StagedDirectory {
 public:
  StagedDirectory(std::filesystem::path final_path, bool force);
  ~StagedDirectory();
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;

  // Where to write while staging.
  const std::filesystem::path& path() const { return staging_path_; }
  const std::filesystem::path& final_path() const { return final_path_; }

  // Moves the staged folder to the final name. Throws InputError on failure.
  void Commit();

 private:
  std::filesystem::path final_path_;
  std::filesystem::path staging_path_;
  bool force_ = false;
  bool committed_ = false;
};

// What to do with the leftover "<out>.partial" of an earlier run that did not finish.
enum class ResumePolicy {
  kRestart,    // always start over (a stage that restarts whole: the temporal trainer)
  kAutomatic,  // continue it when its key matches (build-dataset)
  kExplicit,   // continue it only when asked (--resume) and its key matches (train)
};

// What a leftover "<out>.partial" holds, compared with the key of the run about to start.
enum class Leftover {
  kNone,      // no leftover (or an empty folder: a kill before its key was written)
  kNoKey,     // a folder without a readable key file (not made by ResumableDirectory)
  kSameKey,   // made by a run with this key: resumable
  kOtherKey,  // made by a run with another key (other inputs or options)
};

struct ResumableDirectoryOptions {
  ResumePolicy policy = ResumePolicy::kAutomatic;
  // Replace an existing final folder at Commit(); discard a leftover that cannot be
  // continued (kAutomatic: one of another key; kExplicit: any, when !resume).
  bool force = false;
  bool resume = false;  // kExplicit: continue the leftover (--resume)
  // The key's file inside the folder; Commit() removes it.
  std::string key_file = "resume_key.json";
  // The refusals, each after "<partial> ": a leftover of another key that is not discarded,
  // and (kExplicit) a leftover that is neither resumed nor forced away.
  std::string other_key_refusal =
      "is an unfinished run of other inputs or options; pass --force to discard it";
  std::string unfinished_refusal =
      "holds an unfinished run; pass --resume to continue it or --force to start over";
};

// A resumable output folder: the run works in "<out>.partial" (a fixed name, so that a later
// run finds it) and Commit() moves it to `out`. The folder holds the run's `key` (what it
// is a run of: inputs and options) from its first moment: it is made as "<partial>.new"
// with the key file and renamed, so it appears with its key or not at all (a leftover
// "*.new" is removed). The constructor applies `options.policy` to a leftover:
//   kRestart    removes it and starts over;
//   kAutomatic  continues one of the same key; one without a key or of another key is
//               InputError "<partial> <other_key_refusal>" unless force (then removed);
//   kExplicit   with resume: continues one of the same key; another key is InputError
//               "<partial> <other_key_refusal>", a folder without a key "<partial>
//               <unfinished_refusal>", no leftover "--resume: no unfinished run at
//               <partial>". Without resume: force removes it, else InputError "<partial>
//               <unfinished_refusal>".
// An existing `out` is InputError "<out> already exists; pass --force to replace it" unless
// force. A kRestart folder is removed when the object is destroyed without Commit() (it
// could not be continued); the others stay for the next run (a stop, an exception, a kill).
class ResumableDirectory {
 public:
  ResumableDirectory(std::filesystem::path final_path, Json key, ResumableDirectoryOptions options);
  ~ResumableDirectory();
  ResumableDirectory(const ResumableDirectory&) = delete;
  ResumableDirectory& operator=(const ResumableDirectory&) = delete;

  // "<final_path>.partial": where a run of `final_path` works.
  static std::filesystem::path PartialPath(const std::filesystem::path& final_path);
  // What the leftover of `final_path` holds for a run of `key` (changes nothing). Lets a
  // caller decide before it starts, as the stack decides per member whether to resume.
  static Leftover Inspect(const std::filesystem::path& final_path, const Json& key,
                          const std::string& key_file = ResumableDirectoryOptions().key_file);

  const std::filesystem::path& path() const { return partial_path_; }  // where to write
  const std::filesystem::path& final_path() const { return final_path_; }
  bool resumed() const { return resumed_; }  // the folder is a leftover being continued

  // Removes the key file and moves the folder to the final name, replacing a folder there
  // (force). InputError "cannot move <partial> to <out>: ..." on failure.
  void Commit();

 private:
  void Create() const;  // "<partial>.new" with the key, renamed to the partial name
  std::filesystem::path final_path_, partial_path_;
  Json key_;
  ResumableDirectoryOptions options_;
  bool resumed_ = false;
  bool committed_ = false;
};

}  // namespace pairdepth
