// The tuned filter baselines on a simulated LQ recording against its clean depth: the
// paper's protocol (section 6) in small. The LQ frames are split alternately into a
// validation and a test half; each method's parameters are searched on the validation
// half (filters/search.h) and the mean per-frame RMSE (mm) on the test half is printed
// beside the raw depth's. The target here is the simulator's clean LQ depth (truth/), not
// HQ depth reprojected (that is the dataset builder's and eval's job).
//
//   ./build/bin/pairdepth simulate --seconds 2 --seed 5 --out /tmp/pair
//   ./build/bin/eval_filters --sim /tmp/pair/seq000 --frames 16

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <vector>

#include "bench_util.h"
#include "pairdepth/filters/search.h"
#include "pairdepth/io/image_io.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/io/recording_writer.h"
#include "pairdepth/metrics/depth_error.h"
#include "pairdepth/util/json.h"
#include "pairdepth/util/logging.h"
#include "pairdepth/util/parallel.h"

namespace fs = std::filesystem;
using namespace pairdepth;

int main(int argc, char** argv) {
  CLI::App app("Tuned BF/JBF/RGF against a simulated LQ recording's clean depth");
  std::string sim;
  int frames = 16, threads = 0, max_evaluations = 120;
  app.add_option("--sim", sim, "A simulated take (the folder holding lq/, truth/, truth.json)")
      ->required();
  app.add_option("--frames", frames, "LQ frames used (evenly spread), half validation, half test");
  app.add_option("--max-evaluations", max_evaluations, "Search budget per method");
  app.add_option("--threads", threads, "Worker threads (0 = all cores)");
  CLI11_PARSE(app, argc, argv);
  bench::InitBenchProcess(threads);
  try {
    const Recording lq = ReadNativeRecording(fs::path(sim) / "lq");
    const fs::path truth_path = fs::path(sim) / "truth.json";
    const Json truth = ReadJsonFile(truth_path);
    const double truth_unit_m =
        JsonField(truth_path.string(), &truth)["truth_depth_unit_m"].PositiveDouble();
    const size_t n = std::min<size_t>(static_cast<size_t>(frames), lq.NumFrames());
    std::vector<ValidationFrame> validation, test;
    for (size_t k = 0; k < n; ++k) {
      const size_t i = k * lq.NumFrames() / n;
      const RgbdFrame frame = lq.ReadFrame(i);
      ValidationFrame f;
      f.depth_m = frame.depth_m;
      f.guide = frame.color;  // the simulated LQ recording is registered
      f.target_m = ReadDepthMeters(fs::path(sim) / "truth" / "depth" / (FrameFileStem(i) + ".png"),
                                   truth_unit_m);
      (k % 2 == 0 ? validation : test).push_back(f);
    }
    std::vector<std::optional<double>> raw;
    for (const ValidationFrame& f : test) raw.push_back(FrameRmseM(f.depth_m, f.target_m));
    const double raw_mm = MeanFrameRmseM(raw).value() * 1e3;
    std::printf("%zu validation + %zu test frames of %dx%d from %s\n", validation.size(),
                test.size(), lq.metadata().depth_camera.width, lq.metadata().depth_camera.height,
                sim.c_str());
    std::printf("%-6s %10s %8s %10s %9s %8s  %s\n", "method", "test RMSE", "vs raw", "val RMSE",
                "evals", "time s", "parameters");
    std::printf("%-6s %10.2f %8.3f %10s %9s %8s\n", "raw", raw_mm, 1.0, "", "", "");
    for (FilterMethod method : {FilterMethod::kBilateral, FilterMethod::kJointBilateral,
                                FilterMethod::kRollingGuidance}) {
      FilterSearchOptions options;
      options.base.method = method;
      options.progress = false;
      options.search.max_evaluations = max_evaluations;
      const FilterSearchResult r = SearchFilterParams(validation, options);
      const double test_mm = FilterObjectiveM(test, r.params).value() * 1e3;
      Json params = FilterParamsToJson(r.params);
      params.erase("method");
      std::printf("%-6s %10.2f %8.3f %10.2f %9zu %8.1f  %s\n", FilterMethodName(method).c_str(),
                  test_mm, test_mm / raw_mm, r.objective_m * 1e3, r.trace.size(), r.elapsed_s,
                  params.dump().c_str());
    }
  } catch (const std::exception& error) {
    std::fprintf(stderr, "error: %s\n", error.what());
    return 1;
  }
  return 0;
}
