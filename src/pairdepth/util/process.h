#pragma once
// The process-wide settings of a pairdepth program, made once at its start: logging and
// progress output, util's worker pool, the allocator, and glog (the logger of Ceres and
// LibTorch). pairdepth's libraries never change these on their own; `pairdepth`'s main,
// the bench and eval programs, and a program that uses the libraries call InitProcess once,
// before any other pairdepth call. A library user who leaves it out gets spdlog's and
// glibc's defaults: the same results, Ceres's glog lines on stderr, and a UNet forward
// pass up to 4× slower (memory.h says why).

#include <string>

namespace pairdepth {

struct ProcessOptions {
  // spdlog level: trace, debug, info, warn, error or off (logging.h).
  std::string log_level = "info";
  // Only warnings and errors, no progress bars.
  bool quiet = false;
  // Worker threads of util's pool (parallel.h); 0 = all cores.
  int threads = 0;
  // Keep freed memory for the next allocations (RetainFreedMemory, memory.h).
  bool retain_freed_memory = true;
  // glog's messages to spdlog at debug level, and none on stderr but a fatal error, so that
  // a run at the default level shows nothing from Ceres's solver.
  bool route_glog = true;
};

// Applies `options`. Throws InputError naming a bad log level. May be called again (a
// later call replaces the logging level and the thread count; the allocator setting and
// glog's routing, once made, stay).
void InitProcess(const ProcessOptions& options = {});

}  // namespace pairdepth
