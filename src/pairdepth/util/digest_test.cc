#include "pairdepth/util/digest.h"

#include <gtest/gtest.h>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

TEST(Fnv1a64, KnownVectors) {
  // The reference values of FNV-1a 64 (Fowler, Noll, Vo).
  EXPECT_EQ(Fnv1a64Hex(""), "cbf29ce484222325");
  EXPECT_EQ(Fnv1a64Hex("a"), "af63dc4c8601ec8c");
  EXPECT_EQ(Fnv1a64Hex("foobar"), "85944171f73967e8");
  Fnv1a64 pieces;
  pieces.Update("foo");
  pieces.Update("bar");
  EXPECT_EQ(pieces.Hex(), "85944171f73967e8");
}

TEST(DigestFolder, DependsOnContentAndNamesNotOnCreationOrder) {
  ScopedTempDir a, b;
  WriteFileAtomic(a / "x.txt", "one", false);
  std::filesystem::create_directories(a.path() / "sub");
  WriteFileAtomic(a.path() / "sub" / "y.txt", "two", false);
  std::filesystem::create_directories(b.path() / "sub");
  WriteFileAtomic(b.path() / "sub" / "y.txt", "two", false);
  WriteFileAtomic(b / "x.txt", "one", false);
  const auto all = [](const std::string&) { return true; };
  EXPECT_EQ(DigestFolder(a.path(), all), DigestFolder(b.path(), all));
  // A changed byte, or a file only one side keeps, changes it.
  WriteFileAtomic(b / "x.txt", "onE", true);
  EXPECT_NE(DigestFolder(a.path(), all), DigestFolder(b.path(), all));
  const auto only_sub = [](const std::string& r) { return r.rfind("sub/", 0) == 0; };
  EXPECT_EQ(DigestFolder(a.path(), only_sub), DigestFolder(b.path(), only_sub));
  // A transform sees each kept file (timings dropped before hashing, say).
  const auto same = [](const std::string&, std::string) { return std::string("z"); };
  EXPECT_EQ(DigestFolder(a.path(), all, same), DigestFolder(b.path(), all, same));
  EXPECT_THROW(DigestFolder(a / "nope", all), InputError);
}

}  // namespace
}  // namespace pairdepth
