#pragma once
// Child processes: what the data-parallel tests and benchmark use to run several ranks of
// one training on this machine (each rank a process, as torchrun starts them).

#include <filesystem>
#include <string>
#include <vector>

namespace pairdepth {

struct ChildProcess {
  int pid = 0;
};

// Starts `program` with `args` (argv[1..]) and this process's environment, with each
// "NAME=value" of `env` added or replacing the variable of that name; stdout and stderr go
// to `log` (created or truncated), or stay this process's when `log` is empty. CheckError
// when the program cannot be started.
ChildProcess SpawnProcess(const std::string& program, const std::vector<std::string>& args,
                          const std::vector<std::string>& env, const std::filesystem::path& log);

// Waits for the child: its exit code, 128 + the signal that ended it, or -1 when it was
// still running after `timeout_s` (it is then killed).
int WaitProcess(const ChildProcess& child, double timeout_s);

// A TCP port on 127.0.0.1 that was free a moment ago (for a run's MASTER_PORT).
int FreeLoopbackPort();

// This program's own path (/proc/self/exe).
std::string SelfExecutable();

}  // namespace pairdepth
