// Tests for progress.h: the formatted progress line, silence under --quiet, and use from
// a parallel loop.

#include "pairdepth/util/progress.h"

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <string>

#include "pairdepth/util/check.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"
#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

size_t CountOf(const std::string& text, const std::string& part) {
  size_t count = 0;
  for (size_t pos = text.find(part); pos != std::string::npos; pos = text.find(part, pos + 1)) {
    ++count;
  }
  return count;
}

// ---------------------------------------------------------------------------------------------
// FormatLine

TEST(ProgressFormatLineTest, KnownTotalShowsPercentCountRateAndEta) {
  const std::string line = ProgressBar::FormatLine("convert", "frames", 5, 10, 5.0, false);
  EXPECT_EQ(line, "convert  50% 5/10 frames, 1.0 frames/s, ETA 5s");
  EXPECT_TRUE(Contains(line, "50%"));
  EXPECT_TRUE(Contains(line, "5/10"));
  EXPECT_TRUE(Contains(line, "ETA 5s"));
}

TEST(ProgressFormatLineTest, EtaFollowsTheMeanRate) {
  // 30 of 120 in 15 s: 2 items/s, 90 left -> 45 s.
  EXPECT_EQ(ProgressBar::FormatLine("train", "items", 30, 120, 15.0, false),
            "train  25% 30/120 items, 2.0 items/s, ETA 45s");
  // 1 of 100 in 1 s: 99 s left, shown in minutes and seconds.
  EXPECT_EQ(ProgressBar::FormatLine("x", "items", 1, 100, 1.0, false),
            "x   1% 1/100 items, 1.0 items/s, ETA 1m39s");
  // 1 of 10000 in 1 s: 9999 s -> 2h46m.
  EXPECT_EQ(ProgressBar::FormatLine("x", "items", 1, 10000, 1.0, false),
            "x   0% 1/10000 items, 1.0 items/s, ETA 2h46m");
}

TEST(ProgressFormatLineTest, ATimeLimitCapsTheEta) {
  // 10 of 10000 steps in 20 s would take 11 h; a 60 s limit leaves 40 s.
  EXPECT_EQ(ProgressBar::FormatLine("train", "steps", 10, 10000, 20.0, false, 60.0),
            "train  33% 10/10000 steps, 0.5 steps/s, ETA 40s");  // a third of the time
  // A sooner finish than the limit is shown as it is.
  EXPECT_EQ(ProgressBar::FormatLine("train", "steps", 30, 40, 15.0, false, 600.0),
            "train  75% 30/40 steps, 2.0 steps/s, ETA 5s");
}

TEST(ProgressFormatLineTest, FractionalRate) {
  EXPECT_EQ(ProgressBar::FormatLine("x", "frames", 1, 4, 5.0, false),
            "x  25% 1/4 frames, 0.2 frames/s, ETA 15s");
  EXPECT_EQ(ProgressBar::FormatLine("x", "frames", 2, 4, 3.0, false),
            "x  50% 2/4 frames, 0.7 frames/s, ETA 3s");
}

TEST(ProgressFormatLineTest, NothingDoneYetHasUnknownEta) {
  EXPECT_EQ(ProgressBar::FormatLine("x", "items", 0, 10, 0.0, false),
            "x   0% 0/10 items, 0.0 items/s, ETA ?");
  EXPECT_EQ(ProgressBar::FormatLine("x", "items", 0, 10, 3.0, false),
            "x   0% 0/10 items, 0.0 items/s, ETA ?");
}

TEST(ProgressFormatLineTest, FinishedShowsElapsedTimeInsteadOfEta) {
  EXPECT_EQ(ProgressBar::FormatLine("x", "items", 10, 10, 5.0, false),
            "x 100% 10/10 items, 2.0 items/s, 5s");
  EXPECT_EQ(ProgressBar::FormatLine("x", "items", 600, 600, 125.0, false),
            "x 100% 600/600 items, 4.8 items/s, 2m05s");
}

TEST(ProgressFormatLineTest, MoreThanTotalIsCappedAt100Percent) {
  const std::string line = ProgressBar::FormatLine("x", "items", 12, 10, 6.0, true);
  EXPECT_EQ(line, "x [########################] 100% 12/10 items, 2.0 items/s, 6s");
}

TEST(ProgressFormatLineTest, UnknownTotalShowsCountAndRateOnly) {
  const std::string line = ProgressBar::FormatLine("read", "frames", 5, 0, 2.0, false);
  EXPECT_EQ(line, "read 5 frames, 2.5 frames/s, 2s");
  EXPECT_FALSE(Contains(line, "%"));
  EXPECT_FALSE(Contains(line, "ETA"));
  // No bar either, even on a terminal.
  EXPECT_EQ(ProgressBar::FormatLine("read", "frames", 5, 0, 2.0, true), line);
}

TEST(ProgressFormatLineTest, BarIsFilledInProportion) {
  EXPECT_EQ(ProgressBar::FormatLine("x", "items", 5, 10, 5.0, true),
            "x [############............]  50% 5/10 items, 1.0 items/s, ETA 5s");
  EXPECT_EQ(ProgressBar::FormatLine("x", "items", 0, 10, 1.0, true),
            "x [........................]   0% 0/10 items, 0.0 items/s, ETA ?");
  EXPECT_EQ(ProgressBar::FormatLine("x", "items", 1, 4, 1.0, true),
            "x [######..................]  25% 1/4 items, 1.0 items/s, ETA 3s");
}

// ---------------------------------------------------------------------------------------------
// ProgressBar output

class ProgressBarTest : public ::testing::Test {
 protected:
  ProgressBarTest() : was_enabled_(ProgressEnabled()) {}
  ~ProgressBarTest() override { SetProgressEnabled(was_enabled_); }

  const bool was_enabled_;
};

TEST_F(ProgressBarTest, DisabledPrintsNothingFromAParallelLoop) {
  SetProgressEnabled(false);
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  {
    ProgressBar bar("denoise", 2000, "frames");
    ParallelFor(0, 2000, [&](size_t) { bar.Advance(); });
    bar.Finish();
    bar.Advance(5);  // After Finish: counted, never printed.
  }
  const std::string out = ::testing::internal::GetCapturedStdout();
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(out, "");
  EXPECT_EQ(err, "");
}

TEST_F(ProgressBarTest, EnabledPrintsOneFinalLineWithTheCountFromAllThreads) {
  SetProgressEnabled(true);
  // Captured output is not a terminal, so the bar logs plain lines (to stdout or stderr,
  // wherever the default logger writes); the final line carries the total count.
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  {
    ProgressBar bar("denoise", 2000, "frames");
    ParallelFor(0, 2000, [&](size_t) { bar.Advance(); });
    bar.Finish();
    bar.Finish();  // Idempotent: no second line.
  }                // Nor from the destructor.
  const std::string output =
      ::testing::internal::GetCapturedStdout() + ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(CountOf(output, "denoise"), 1u) << output;
  EXPECT_TRUE(Contains(output, "denoise 100% 2000/2000 frames, ")) << output;
  EXPECT_FALSE(Contains(output, "ETA")) << output;
}

TEST_F(ProgressBarTest, APrefixScopeLabelsEveryLineAndRestoresThePreviousOne) {
  SetProgressEnabled(true);
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  {
    ScopedProgressPrefix outer("[2/5 align] ");
    {
      ScopedProgressPrefix inner("[2/5 align seq001] ");
      EXPECT_EQ(ProgressPrefix(), "[2/5 align seq001] ");
      ProgressBar bar("features", 4, "frames");
      bar.Advance(4);
    }
    EXPECT_EQ(ProgressPrefix(), "[2/5 align] ");
  }
  EXPECT_EQ(ProgressPrefix(), "");
  const std::string output =
      ::testing::internal::GetCapturedStdout() + ::testing::internal::GetCapturedStderr();
  EXPECT_TRUE(Contains(output, "[2/5 align seq001] features 100% 4/4 frames")) << output;
}

TEST_F(ProgressBarTest, DestructorFinishes) {
  SetProgressEnabled(true);
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  {
    ProgressBar bar("scan", 0, "files");
    bar.Advance(3);
    bar.Advance(4);
  }
  const std::string output =
      ::testing::internal::GetCapturedStdout() + ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(CountOf(output, "scan 7 files, "), 1u) << output;
}

TEST_F(ProgressBarTest, QuietStateIsTakenWhenTheBarIsCreated) {
  SetProgressEnabled(false);
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  {
    ProgressBar bar("quiet", 10);
    SetProgressEnabled(true);
    bar.Advance(10);
  }
  const std::string output =
      ::testing::internal::GetCapturedStdout() + ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(output, "");
}

// ---------------------------------------------------------------------------------------------
// logging.h: --log-level and --quiet, which decide whether progress is shown.

TEST_F(ProgressBarTest, InitLoggingRejectsAnUnknownLevelAndQuietSilencesProgress) {
  try {
    InitLogging("loud", false);
    FAIL() << "nothing thrown";
  } catch (const InputError& error) {
    EXPECT_EQ(std::string(error.what()),
              "--log-level: unknown level 'loud' (use trace, debug, info, warn, error or off)");
  }
  SetProgressEnabled(true);
  InitLogging("info", /*quiet=*/true);
  EXPECT_FALSE(ProgressEnabled());
  EXPECT_EQ(spdlog::get_level(), spdlog::level::warn);  // --quiet raises info to warn.
  // A second call replaces the settings instead of failing on the existing logger.
  InitLogging("debug", /*quiet=*/false);
  EXPECT_TRUE(ProgressEnabled());
  EXPECT_EQ(spdlog::get_level(), spdlog::level::debug);
  InitLogging("error", /*quiet=*/true);
  EXPECT_FALSE(ProgressEnabled());
  EXPECT_EQ(spdlog::get_level(), spdlog::level::err);  // Already above warn: kept.

  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  {
    ProgressBar bar("quiet", 3);
    bar.Advance(3);
  }
  const std::string output =
      ::testing::internal::GetCapturedStdout() + ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(output, "");
  spdlog::set_level(spdlog::level::info);
}

}  // namespace
}  // namespace pairdepth
