// The pairdepth command-line tool: `pairdepth <command> [options]`.
// This is the only place that catches exceptions: a user error prints one line and exits 1.

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <opencv2/core.hpp>

#include "pairdepth/exe/command.h"
#include "pairdepth/exe/output.h"
#include "pairdepth/util/check.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/process.h"

#ifndef PAIRDEPTH_VERSION
#define PAIRDEPTH_VERSION "unknown"
#endif

namespace pairdepth {
namespace {

int Main(int argc, char** argv) {
  CLI::App app{
      "pairdepth: learn to denoise a low-quality depth camera from recordings made "
      "beside a better one",
      "pairdepth"};
  app.require_subcommand(1);
  app.fallthrough();
  app.set_version_flag("--version", PAIRDEPTH_VERSION);
  int threads = 0;
  bool quiet = false;
  std::string log_level = "info";
  std::string config_path;
  bool print_config = false;
  app.add_option("--threads", threads, "Worker threads (0 = all cores)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--quiet,-q", quiet, "Only warnings and errors; no progress bars");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->capture_default_str();
  app.add_option("--config", config_path,
                 "JSON file of option values: {\"<command>\": {\"<flag>\": value}}; flags on "
                 "the command line win");
  app.add_flag("--print-config", print_config,
               "Print the command's effective options as a --config JSON and exit");

  std::vector<std::unique_ptr<Command>> commands;
  commands.push_back(MakeInfoCommand());
  commands.push_back(MakeConvertCommand());
  commands.push_back(MakeSimulateCommand());
  commands.push_back(MakeAlignCommand());
  commands.push_back(MakeBuildDatasetCommand());
  commands.push_back(MakeTrainCommand());
  commands.push_back(MakeFilterCommand());
  commands.push_back(MakeDenoiseCommand());
  commands.push_back(MakeEvalCommand());
  commands.push_back(MakeDemoCommand());
  commands.push_back(MakeMeshDistanceCommand());
  commands.push_back(MakeFuseCommand());
  commands.push_back(MakeExportCommand());
  commands.push_back(MakeDatasetCommand());
  std::vector<CLI::App*> subcommands;
  for (auto& command : commands) {
    CLI::App* sub = app.add_subcommand(command->Name(), command->Description());
    command->Register(sub);
    subcommands.push_back(sub);
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error);
  }

  ProcessOptions process;
  process.log_level = log_level;
  process.quiet = quiet;
  process.threads = threads;
  InitProcess(process);

  for (size_t i = 0; i < commands.size(); ++i) {
    if (!subcommands[i]->parsed()) continue;
    Command& command = *commands[i];
    if (!config_path.empty()) {
      const Json config = ReadJsonFile(config_path);
      for (const auto& binder : command.binders()) binder->ApplyConfig(config, config_path);
    }
    if (print_config) {
      Json section = Json::object();
      for (const auto& binder : command.binders()) section.update(binder->ToJson());
      PrintText(Json{{command.Name(), section}}.dump(2), true);
      return 0;
    }
    return command.Run();
  }
  return 1;
}

}  // namespace
}  // namespace pairdepth

int main(int argc, char** argv) {
  try {
    return pairdepth::Main(argc, argv);
  } catch (const pairdepth::InputError& error) {
    std::fprintf(stderr, "error: %s\n", error.what());
  } catch (const pairdepth::CheckError& error) {
    std::fprintf(stderr, "internal error (please report): %s\n", error.what());
  } catch (const cv::Exception& error) {
    std::fprintf(stderr, "error (OpenCV): %s\n", error.what());
  } catch (const std::exception& error) {
    std::fprintf(stderr, "error: %s\n", error.what());
  }
  return 1;
}
