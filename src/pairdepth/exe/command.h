#pragma once
// The `pairdepth` commands. Each command declares its flags on its CLI11 subcommand
// (options structs go through OptionsBinder so --config can set them too) and runs by
// calling the library. Only main.cc catches exceptions.

#include <CLI/CLI.hpp>
#include <memory>
#include <string>
#include <vector>

#include "pairdepth/io/readers.h"
#include "pairdepth/util/options.h"

namespace pairdepth {

class Command {
 public:
  virtual ~Command() = default;
  virtual std::string Name() const = 0;
  virtual std::string Description() const = 0;
  // Declares positionals and flags on `app` (the subcommand).
  virtual void Register(CLI::App* app) = 0;
  // Runs after parsing and config; returns the exit code.
  virtual int Run() = 0;

  // The option bindings of this command, for --config and --print-config.
  std::vector<std::unique_ptr<OptionsBinder>>& binders() { return binders_; }

 protected:
  OptionsBinder& NewBinder(CLI::App* app) {
    binders_.push_back(std::make_unique<OptionsBinder>(app, Name()));
    return *binders_.back();
  }

 private:
  std::vector<std::unique_ptr<OptionsBinder>> binders_;
};

// The flags of RecordingReaderOptions (--from, --intrinsics, --tum-preset, ...).
void AddRecordingReaderOptions(OptionsBinder& binder, RecordingReaderOptions* options);

std::unique_ptr<Command> MakeInfoCommand();
std::unique_ptr<Command> MakeConvertCommand();
std::unique_ptr<Command> MakeSimulateCommand();
std::unique_ptr<Command> MakeAlignCommand();
std::unique_ptr<Command> MakeBuildDatasetCommand();
std::unique_ptr<Command> MakeTrainCommand();
std::unique_ptr<Command> MakeFilterCommand();
std::unique_ptr<Command> MakeDenoiseCommand();
std::unique_ptr<Command> MakeEvalCommand();
std::unique_ptr<Command> MakeDemoCommand();
std::unique_ptr<Command> MakeMeshDistanceCommand();
std::unique_ptr<Command> MakeFuseCommand();
std::unique_ptr<Command> MakeExportCommand();
std::unique_ptr<Command> MakeDatasetCommand();

}  // namespace pairdepth
