// Child processes: exit codes, signals, timeouts, the environment and the log.

#include "pairdepth/util/subprocess.h"

#include <gtest/gtest.h>

#include <chrono>

#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

TEST(Subprocess, ExitCodeEnvironmentAndLog) {
  ScopedTempDir dir;
  const ChildProcess c =
      SpawnProcess("/bin/sh", {"-c", "echo \"$PAIRDEPTH_X\"; echo err >&2; exit 3"},
                   {"PAIRDEPTH_X=hello"}, dir / "log");
  EXPECT_EQ(WaitProcess(c, 10), 3);
  EXPECT_EQ(ReadFileBytes(dir / "log"), "hello\nerr\n");
}

TEST(Subprocess, SignalAndTimeout) {
  const ChildProcess killed = SpawnProcess("/bin/sh", {"-c", "kill -9 $$"}, {}, "");
  EXPECT_EQ(WaitProcess(killed, 10), 128 + 9);
  const auto start = std::chrono::steady_clock::now();
  const ChildProcess slow = SpawnProcess("/bin/sleep", {"30"}, {}, "");
  EXPECT_EQ(WaitProcess(slow, 0.3), -1);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 10.0);
  EXPECT_THROW(SpawnProcess("/nonexistent/program", {}, {}, ""), CheckError);
}

TEST(Subprocess, FreePortAndSelf) {
  const int port = FreeLoopbackPort();
  EXPECT_GT(port, 1023);
  EXPECT_LE(port, 65535);
  EXPECT_NE(SelfExecutable().find("util_subprocess_test"), std::string::npos);
}

}  // namespace
}  // namespace pairdepth
