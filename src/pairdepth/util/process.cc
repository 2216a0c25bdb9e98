#include "pairdepth/util/process.h"

#include <glog/logging.h>
#include <spdlog/spdlog.h>

#include <mutex>

#include "pairdepth/util/logging.h"
#include "pairdepth/util/memory.h"
#include "pairdepth/util/parallel.h"

namespace pairdepth {
namespace {

// glog messages (Ceres's, LibTorch's) as spdlog debug lines.
class SpdlogSink : public google::LogSink {
 public:
  void send(google::LogSeverity severity, const char* /*full_filename*/, const char* base_filename,
            int line, const google::LogMessageTime& /*time*/, const char* message,
            size_t message_len) override {
    spdlog::debug("glog ({}:{}, severity {}): {}", base_filename, line, static_cast<int>(severity),
                  std::string(message, message_len));
  }
};

void RouteGlogToSpdlog() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (!google::IsGoogleLoggingInitialized()) google::InitGoogleLogging("pairdepth");
    // No log files, nothing on stderr but a fatal error; every message to the sink.
    for (google::LogSeverity s :
         {google::GLOG_INFO, google::GLOG_WARNING, google::GLOG_ERROR, google::GLOG_FATAL}) {
      google::SetLogDestination(s, "");
    }
    FLAGS_logtostderr = false;
    FLAGS_alsologtostderr = false;
    FLAGS_stderrthreshold = google::GLOG_FATAL;
    static SpdlogSink sink;
    google::AddLogSink(&sink);
  });
}

}  // namespace

void InitProcess(const ProcessOptions& options) {
  InitLogging(options.log_level, options.quiet);
  SetNumThreads(options.threads);
  if (options.retain_freed_memory) RetainFreedMemory();
  if (options.route_glog) RouteGlogToSpdlog();
}

}  // namespace pairdepth
