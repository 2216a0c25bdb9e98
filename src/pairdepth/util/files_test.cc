// Tests for files.h: reading user files, atomic writes and staged output folders.

#include "pairdepth/util/files.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "pairdepth/util/check.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/testing.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

// The names of the entries directly in `folder`, sorted.
std::vector<std::string> ListNames(const fs::path& folder) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(folder)) {
    names.push_back(entry.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

using Names = std::vector<std::string>;

// ---------------------------------------------------------------------------------------------
// ReadTextFile

TEST(ReadTextFileTest, ReadsTheWholeFileByteForByte) {
  ScopedTempDir dir;
  const std::string content("line 1\r\nline 2\n\0binary\xff", 23);
  WriteTestFile(dir / "a.txt", content);
  EXPECT_EQ(ReadTextFile(dir / "a.txt"), content);
}

TEST(ReadTextFileTest, ReadsAnEmptyFile) {
  ScopedTempDir dir;
  WriteTestFile(dir / "empty.txt", "");
  EXPECT_EQ(ReadTextFile(dir / "empty.txt"), "");
}

TEST(ReadTextFileTest, MissingFileThrowsInputErrorNamingThePath) {
  ScopedTempDir dir;
  const fs::path missing = dir / "no_such_file.csv";
  const std::string message = InputErrorMessage([&] { ReadTextFile(missing); });
  EXPECT_NE(message.find(missing.string()), std::string::npos) << message;
  EXPECT_NE(message.find("does not exist"), std::string::npos) << message;
}

TEST(ReadTextFileTest, FolderThrowsInputErrorNamingThePath) {
  ScopedTempDir dir;
  fs::create_directory(dir / "sub");
  const std::string message = InputErrorMessage([&] { ReadTextFile(dir / "sub"); });
  EXPECT_NE(message.find((dir / "sub").string()), std::string::npos) << message;
  EXPECT_NE(message.find("folder"), std::string::npos) << message;
}

TEST(ReadTextFileTest, FileLargerThanTheLimitIsRefused) {
  ScopedTempDir dir;
  WriteTestFile(dir / "big.txt", std::string(100, 'x'));
  EXPECT_EQ(ReadTextFile(dir / "big.txt", 100), std::string(100, 'x'));
  const std::string message = InputErrorMessage([&] { ReadTextFile(dir / "big.txt", 99); });
  EXPECT_NE(message.find((dir / "big.txt").string()), std::string::npos) << message;
  EXPECT_NE(message.find("100 bytes"), std::string::npos) << message;
  EXPECT_NE(message.find("99"), std::string::npos) << message;
}

// ---------------------------------------------------------------------------------------------
// WriteFileAtomic

TEST(WriteFileAtomicTest, WritesTheContent) {
  ScopedTempDir dir;
  const std::string content("a,b\n1,2\n\0\xfe", 11);
  WriteFileAtomic(dir / "out.csv", content, /*overwrite=*/false);
  EXPECT_EQ(ReadFileBytes(dir / "out.csv"), content);
  EXPECT_EQ(ListNames(dir.path()), (Names{"out.csv"}));
}

TEST(WriteFileAtomicTest, WritesAnEmptyFile) {
  ScopedTempDir dir;
  WriteFileAtomic(dir / "empty", "", false);
  ASSERT_TRUE(fs::is_regular_file(dir / "empty"));
  EXPECT_EQ(fs::file_size(dir / "empty"), 0u);
}

TEST(WriteFileAtomicTest, RefusesAnExistingFileWithoutOverwriteAndLeavesItUnchanged) {
  ScopedTempDir dir;
  WriteTestFile(dir / "out.json", "old");
  const std::string message =
      InputErrorMessage([&] { WriteFileAtomic(dir / "out.json", "new", false); });
  EXPECT_NE(message.find((dir / "out.json").string()), std::string::npos) << message;
  EXPECT_NE(message.find("--force"), std::string::npos) << message;
  EXPECT_EQ(ReadFileBytes(dir / "out.json"), "old");
  EXPECT_EQ(ListNames(dir.path()), (Names{"out.json"}));
}

TEST(WriteFileAtomicTest, OverwritesWhenAllowedAndLeavesNoTemporaryFiles) {
  ScopedTempDir dir;
  WriteTestFile(dir / "out.json", "a much longer old content");
  WriteFileAtomic(dir / "out.json", "new", /*overwrite=*/true);
  EXPECT_EQ(ReadFileBytes(dir / "out.json"), "new");
  WriteFileAtomic(dir / "out.json", "newer", /*overwrite=*/true);
  EXPECT_EQ(ReadFileBytes(dir / "out.json"), "newer");
  EXPECT_EQ(ListNames(dir.path()), (Names{"out.json"}));
}

TEST(WriteFileAtomicTest, ManyWritesLeaveOnlyTheFinalFiles) {
  ScopedTempDir dir;
  for (int i = 0; i < 20; ++i) {
    WriteFileAtomic(dir / ("f" + std::to_string(i % 4)), std::to_string(i), true);
  }
  EXPECT_EQ(ListNames(dir.path()), (Names{"f0", "f1", "f2", "f3"}));
  EXPECT_EQ(ReadFileBytes(dir / "f3"), "19");
}

TEST(WriteFileAtomicTest, WithoutSyncStillWritesAndRefusesLikeWithSync) {
  ScopedTempDir dir;
  WriteFileAtomic(dir / "frame.png", "png bytes", /*overwrite=*/false, /*sync=*/false);
  EXPECT_EQ(ReadFileBytes(dir / "frame.png"), "png bytes");
  EXPECT_THROW(WriteFileAtomic(dir / "frame.png", "other", false, false), InputError);
  EXPECT_EQ(ReadFileBytes(dir / "frame.png"), "png bytes");
  WriteFileAtomic(dir / "frame.png", "other", /*overwrite=*/true, /*sync=*/false);
  EXPECT_EQ(ReadFileBytes(dir / "frame.png"), "other");
  EXPECT_EQ(ListNames(dir.path()), (Names{"frame.png"}));
}

TEST(WriteFileAtomicTest, MissingParentFolderThrowsNamingThePath) {
  ScopedTempDir dir;
  const fs::path path = dir / "no" / "such" / "out.txt";
  const std::string message = InputErrorMessage([&] { WriteFileAtomic(path, "x", false); });
  EXPECT_NE(message.find(path.string()), std::string::npos) << message;
  EXPECT_NE(message.find("does not exist"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(dir / "no"));
}

TEST(WriteFileAtomicTest, CannotReplaceAFolderAndLeavesNoTemporaryFile) {
  ScopedTempDir dir;
  fs::create_directory(dir / "out");
  WriteTestFile(dir / "out" / "keep.txt", "keep");
  EXPECT_THROW(WriteFileAtomic(dir / "out", "x", /*overwrite=*/true), InputError);
  EXPECT_EQ(ReadFileBytes(dir / "out" / "keep.txt"), "keep");
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
}

TEST(CheckOutputPathFreeTest, ThrowsOnlyForAnExistingPathWithoutForce) {
  ScopedTempDir dir;
  EXPECT_NO_THROW(CheckOutputPathFree(dir / "free", false));
  EXPECT_NO_THROW(CheckOutputPathFree(dir / "free", true));
  WriteTestFile(dir / "taken", "x");
  const std::string message = InputErrorMessage([&] { CheckOutputPathFree(dir / "taken", false); });
  EXPECT_EQ(message, (dir / "taken").string() + " already exists; pass --force to replace it");
  EXPECT_NO_THROW(CheckOutputPathFree(dir / "taken", true));
  EXPECT_EQ(ReadFileBytes(dir / "taken"), "x");
}

// ---------------------------------------------------------------------------------------------
// StagedDirectory

TEST(StagedDirectoryTest, StagesUnderAHiddenSiblingName) {
  ScopedTempDir dir;
  StagedDirectory staged(dir / "out", false);
  EXPECT_EQ(staged.final_path(), dir / "out");
  EXPECT_EQ(staged.path().parent_path(), dir.path());
  EXPECT_NE(staged.path(), staged.final_path());
  EXPECT_EQ(staged.path().filename().string().rfind(".out.partial-", 0), 0u) << staged.path();
  EXPECT_TRUE(fs::is_directory(staged.path()));
  EXPECT_TRUE(fs::is_empty(staged.path()));
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(StagedDirectoryTest, WithoutCommitTheFinalPathNeverAppearsAndStagingIsRemoved) {
  ScopedTempDir dir;
  fs::path staging;
  {
    StagedDirectory staged(dir / "out", false);
    staging = staged.path();
    WriteTestFile(staged.path() / "a.txt", "a");
    WriteTestFile(staged.path() / "sub" / "b.txt", "b");
    EXPECT_FALSE(fs::exists(dir / "out"));
  }
  EXPECT_FALSE(fs::exists(staging));
  EXPECT_FALSE(fs::exists(dir / "out"));
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(StagedDirectoryTest, AnExceptionBeforeCommitLeavesNothingBehind) {
  ScopedTempDir dir;
  try {
    StagedDirectory staged(dir / "out", false);
    WriteTestFile(staged.path() / "half.bin", "half");
    THROW_INPUT_ERROR << "stage 2 failed";
  } catch (const InputError&) {
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(StagedDirectoryTest, CommitMovesTheStagedFolderIntoPlace) {
  ScopedTempDir dir;
  fs::path staging;
  {
    StagedDirectory staged(dir / "out", false);
    staging = staged.path();
    WriteTestFile(staged.path() / "a.txt", "a");
    WriteTestFile(staged.path() / "sub" / "b.txt", "b");
    staged.Commit();
    EXPECT_FALSE(fs::exists(staging));
    EXPECT_EQ(ReadFileBytes(dir / "out" / "a.txt"), "a");
  }
  // The destructor after Commit must not remove the result.
  EXPECT_EQ(ReadFileBytes(dir / "out" / "a.txt"), "a");
  EXPECT_EQ(ReadFileBytes(dir / "out" / "sub" / "b.txt"), "b");
  EXPECT_FALSE(fs::exists(staging));
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
}

TEST(StagedDirectoryTest, CreatesMissingParentFolders) {
  ScopedTempDir dir;
  StagedDirectory staged(dir / "a" / "b" / "out", false);
  WriteTestFile(staged.path() / "x", "x");
  staged.Commit();
  EXPECT_EQ(ReadFileBytes(dir / "a" / "b" / "out" / "x"), "x");
}

TEST(StagedDirectoryTest, TrailingSlashNamesTheSameFolder) {
  ScopedTempDir dir;
  StagedDirectory staged(dir.path() / "out/", false);
  EXPECT_EQ(staged.final_path(), dir / "out");
  EXPECT_EQ(staged.path().parent_path(), dir.path());
  staged.Commit();
  EXPECT_TRUE(fs::is_directory(dir / "out"));
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
}

TEST(StagedDirectoryTest, ExistingFinalPathWithoutForceThrowsAndLeavesItUntouched) {
  ScopedTempDir dir;
  WriteTestFile(dir / "out" / "old.txt", "old");
  const std::string message =
      InputErrorMessage([&] { StagedDirectory staged(dir / "out", /*force=*/false); });
  EXPECT_NE(message.find((dir / "out").string()), std::string::npos) << message;
  EXPECT_NE(message.find("--force"), std::string::npos) << message;
  EXPECT_EQ(ReadFileBytes(dir / "out" / "old.txt"), "old");
  EXPECT_EQ(ListNames(dir / "out"), (Names{"old.txt"}));
  // No staging folder was left behind.
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
}

TEST(StagedDirectoryTest, WithForceTheOldFolderIsReplacedOnlyAtCommit) {
  ScopedTempDir dir;
  WriteTestFile(dir / "out" / "old.txt", "old");
  {
    StagedDirectory staged(dir / "out", /*force=*/true);
    WriteTestFile(staged.path() / "new.txt", "new");
    // Before Commit the old result is still complete.
    EXPECT_EQ(ReadFileBytes(dir / "out" / "old.txt"), "old");
    EXPECT_EQ(ListNames(dir / "out"), (Names{"old.txt"}));
    staged.Commit();
  }
  EXPECT_EQ(ListNames(dir / "out"), (Names{"new.txt"}));
  EXPECT_EQ(ReadFileBytes(dir / "out" / "new.txt"), "new");
  // Neither the staging folder nor a backup of the old one remains.
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
}

TEST(StagedDirectoryTest, WithForceButNoCommitTheOldFolderSurvives) {
  ScopedTempDir dir;
  WriteTestFile(dir / "out" / "old.txt", "old");
  {
    StagedDirectory staged(dir / "out", /*force=*/true);
    WriteTestFile(staged.path() / "new.txt", "new");
  }
  EXPECT_EQ(ListNames(dir / "out"), (Names{"old.txt"}));
  EXPECT_EQ(ReadFileBytes(dir / "out" / "old.txt"), "old");
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
}

TEST(StagedDirectoryTest, ExistingFileAtTheFinalPathIsRefusedEvenWithForce) {
  ScopedTempDir dir;
  WriteTestFile(dir / "out", "a file");
  const std::string message =
      InputErrorMessage([&] { StagedDirectory staged(dir / "out", /*force=*/true); });
  EXPECT_NE(message.find((dir / "out").string()), std::string::npos) << message;
  EXPECT_NE(message.find("not a folder"), std::string::npos) << message;
  EXPECT_EQ(ReadFileBytes(dir / "out"), "a file");
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
}

TEST(StagedDirectoryTest, FinalPathCreatedWhileStagingIsNotReplacedWithoutForce) {
  ScopedTempDir dir;
  {
    StagedDirectory staged(dir / "out", /*force=*/false);
    WriteTestFile(staged.path() / "new.txt", "new");
    WriteTestFile(dir / "out" / "other.txt", "someone else's");
    const std::string message = InputErrorMessage([&] { staged.Commit(); });
    EXPECT_NE(message.find("already exists"), std::string::npos) << message;
  }
  EXPECT_EQ(ListNames(dir / "out"), (Names{"other.txt"}));
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
}

TEST(StagedDirectoryTest, SecondCommitIsAProgrammingError) {
  ScopedTempDir dir;
  StagedDirectory staged(dir / "out", false);
  staged.Commit();
  EXPECT_THROW(staged.Commit(), CheckError);
  EXPECT_TRUE(fs::is_directory(dir / "out"));
}

TEST(StagedDirectoryTest, TwoStagedFoldersForDifferentOutputsDoNotCollide) {
  ScopedTempDir dir;
  StagedDirectory a(dir / "a", false);
  StagedDirectory b(dir / "b", false);
  EXPECT_NE(a.path(), b.path());
  WriteTestFile(a.path() / "x", "a");
  WriteTestFile(b.path() / "x", "b");
  b.Commit();
  a.Commit();
  EXPECT_EQ(ReadFileBytes(dir / "a" / "x"), "a");
  EXPECT_EQ(ReadFileBytes(dir / "b" / "x"), "b");
  EXPECT_EQ(ListNames(dir.path()), (Names{"a", "b"}));
}

// ---------------------------------------------------------------------------------------------
// ResumableDirectory

const Json kKeyA = {{"options", {{"steps", 10}}}};
const Json kKeyB = {{"options", {{"steps", 20}}}};

ResumableDirectoryOptions Policy(ResumePolicy policy, bool force = false, bool resume = false) {
  ResumableDirectoryOptions o;
  o.policy = policy;
  o.force = force;
  o.resume = resume;
  o.other_key_refusal = "is of another key";
  o.unfinished_refusal = "is unfinished";
  return o;
}

// A run of `key` that stops after writing `file` (as a kill would: the leftover stays).
void StopARun(const fs::path& out, const Json& key, ResumePolicy policy, const std::string& file) {
  ResumableDirectory run(out, key, Policy(policy));
  WriteTestFile(run.path() / file, "work");
}

TEST(ResumableDirectoryTest, WorksUnderPartialWithItsKeyFromTheStart) {
  ScopedTempDir dir;
  ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kAutomatic));
  EXPECT_EQ(run.path(), dir / "out.partial");
  EXPECT_EQ(ResumableDirectory::PartialPath(dir / "out"), dir / "out.partial");
  EXPECT_FALSE(run.resumed());
  EXPECT_EQ(ListNames(dir.path()), (Names{"out.partial"}));
  EXPECT_EQ(ReadJsonFile(run.path() / "resume_key.json"), kKeyA);
  EXPECT_EQ(ResumableDirectory::Inspect(dir / "out", kKeyA), Leftover::kSameKey);
  EXPECT_EQ(ResumableDirectory::Inspect(dir / "out", kKeyB), Leftover::kOtherKey);
  EXPECT_EQ(ResumableDirectory::Inspect(dir / "elsewhere", kKeyA), Leftover::kNone);
}

TEST(ResumableDirectoryTest, CommitRemovesTheKeyAndReplacesTheFinalFolder) {
  ScopedTempDir dir;
  WriteTestFile(dir / "out" / "old.txt", "old");
  ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kAutomatic, /*force=*/true));
  WriteTestFile(run.path() / "new.txt", "new");
  EXPECT_EQ(ListNames(dir / "out"), (Names{"old.txt"}));  // untouched until Commit
  run.Commit();
  EXPECT_EQ(ListNames(dir / "out"), (Names{"new.txt"}));
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
  EXPECT_THROW(run.Commit(), CheckError);
}

TEST(ResumableDirectoryTest, AnExistingFinalFolderNeedsForce) {
  ScopedTempDir dir;
  fs::create_directory(dir / "out");
  const std::string message = InputErrorMessage(
      [&] { ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kAutomatic)); });
  EXPECT_NE(message.find((dir / "out").string() + " already exists; pass --force"),
            std::string::npos)
      << message;
  EXPECT_EQ(ListNames(dir.path()), (Names{"out"}));
}

TEST(ResumableDirectoryTest, AutomaticResumesTheSameKey) {
  ScopedTempDir dir;
  StopARun(dir / "out", kKeyA, ResumePolicy::kAutomatic, "done.txt");
  ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kAutomatic));
  EXPECT_TRUE(run.resumed());
  EXPECT_EQ(ReadFileBytes(run.path() / "done.txt"), "work");
  run.Commit();
  EXPECT_EQ(ListNames(dir / "out"), (Names{"done.txt"}));
}

TEST(ResumableDirectoryTest, AutomaticRefusesAnotherKeyNamingTheFolderUnlessForced) {
  ScopedTempDir dir;
  StopARun(dir / "out", kKeyA, ResumePolicy::kAutomatic, "done.txt");
  const std::string message = InputErrorMessage(
      [&] { ResumableDirectory run(dir / "out", kKeyB, Policy(ResumePolicy::kAutomatic)); });
  EXPECT_NE(message.find((dir / "out.partial").string() + " is of another key"), std::string::npos)
      << message;
  EXPECT_TRUE(fs::exists(dir / "out.partial" / "done.txt"));  // refused: left as it was
  ResumableDirectory run(dir / "out", kKeyB, Policy(ResumePolicy::kAutomatic, /*force=*/true));
  EXPECT_FALSE(run.resumed());
  EXPECT_EQ(ListNames(run.path()), (Names{"resume_key.json"}));  // started over
  EXPECT_EQ(ReadJsonFile(run.path() / "resume_key.json"), kKeyB);
}

TEST(ResumableDirectoryTest, AutomaticTreatsAFolderWithoutAKeyAsAnotherRun) {
  ScopedTempDir dir;
  WriteTestFile(dir / "out.partial" / "stray.txt", "?");
  EXPECT_EQ(ResumableDirectory::Inspect(dir / "out", kKeyA), Leftover::kNoKey);
  EXPECT_NE(InputErrorMessage([&] {
              ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kAutomatic));
            }).find("is of another key"),
            std::string::npos);
  WriteTestFile(dir / "out.partial" / "resume_key.json", "{not json");
  EXPECT_EQ(ResumableDirectory::Inspect(dir / "out", kKeyA), Leftover::kNoKey);
}

TEST(ResumableDirectoryTest, ALeftoverNewFolderOrAnEmptyPartialIsRemoved) {
  ScopedTempDir dir;
  // A kill between making "<partial>.new" and renaming it, and an empty partial folder.
  WriteTestFile(dir / "out.partial.new" / "resume_key.json", kKeyB.dump());
  fs::create_directory(dir / "out.partial");
  EXPECT_EQ(ResumableDirectory::Inspect(dir / "out", kKeyA), Leftover::kNone);
  ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kAutomatic));
  EXPECT_FALSE(run.resumed());
  EXPECT_EQ(ListNames(dir.path()), (Names{"out.partial"}));
  EXPECT_EQ(ReadJsonFile(run.path() / "resume_key.json"), kKeyA);
}

TEST(ResumableDirectoryTest, RestartStartsOverAndRemovesAnUncommittedFolder) {
  ScopedTempDir dir;
  WriteTestFile(dir / "out.partial" / "old.txt", "old");
  {
    ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kRestart));
    EXPECT_FALSE(run.resumed());
    EXPECT_EQ(ListNames(run.path()), (Names{"resume_key.json"}));
  }
  EXPECT_EQ(ListNames(dir.path()), Names{});  // it could not be continued anyway
  {
    ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kRestart));
    WriteTestFile(run.path() / "model.txt", "m");
    run.Commit();
  }
  EXPECT_EQ(ListNames(dir / "out"), (Names{"model.txt"}));
}

TEST(ResumableDirectoryTest, ExplicitRefusesALeftoverWithoutResume) {
  ScopedTempDir dir;
  StopARun(dir / "out", kKeyA, ResumePolicy::kExplicit, "checkpoint.txt");
  const std::string message = InputErrorMessage(
      [&] { ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kExplicit)); });
  EXPECT_NE(message.find((dir / "out.partial").string() + " is unfinished"), std::string::npos)
      << message;
  EXPECT_TRUE(fs::exists(dir / "out.partial" / "checkpoint.txt"));
}

TEST(ResumableDirectoryTest, ExplicitResumesTheSameKeyOnlyWithResume) {
  ScopedTempDir dir;
  StopARun(dir / "out", kKeyA, ResumePolicy::kExplicit, "checkpoint.txt");
  const auto resume = Policy(ResumePolicy::kExplicit, /*force=*/false, /*resume=*/true);
  EXPECT_NE(InputErrorMessage([&] {
              ResumableDirectory run(dir / "out", kKeyB, resume);
            }).find((dir / "out.partial").string() + " is of another key"),
            std::string::npos);
  ResumableDirectory run(dir / "out", kKeyA, resume);
  EXPECT_TRUE(run.resumed());
  EXPECT_TRUE(fs::exists(run.path() / "checkpoint.txt"));
}

TEST(ResumableDirectoryTest, ExplicitResumeNeedsALeftoverWithAKey) {
  ScopedTempDir dir;
  const auto resume = Policy(ResumePolicy::kExplicit, /*force=*/false, /*resume=*/true);
  EXPECT_NE(InputErrorMessage([&] {
              ResumableDirectory run(dir / "out", kKeyA, resume);
            }).find("--resume: no unfinished run at " + (dir / "out.partial").string()),
            std::string::npos);
  EXPECT_EQ(ListNames(dir.path()), Names{});
  WriteTestFile(dir / "out.partial" / "stray.txt", "?");
  EXPECT_NE(InputErrorMessage([&] {
              ResumableDirectory run(dir / "out", kKeyA, resume);
            }).find("is unfinished"),
            std::string::npos);
}

TEST(ResumableDirectoryTest, ExplicitForceWithoutResumeStartsOver) {
  ScopedTempDir dir;
  StopARun(dir / "out", kKeyA, ResumePolicy::kExplicit, "checkpoint.txt");
  ResumableDirectory run(dir / "out", kKeyA, Policy(ResumePolicy::kExplicit, /*force=*/true));
  EXPECT_FALSE(run.resumed());
  EXPECT_EQ(ListNames(run.path()), (Names{"resume_key.json"}));
}

}  // namespace
}  // namespace pairdepth
