#pragma once
// For the train/ tests: a small dataset of simulated default-preset takes, aligned with the
// simulator's true Δ and extrinsic (alignment/KnownAlignment), masked by the true person mask.

#include <filesystem>
#include <string>
#include <vector>

#include "pairdepth/alignment/alignment.h"
#include "pairdepth/dataset/dataset.h"
#include "pairdepth/dataset/true_alignment.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/files.h"

namespace pairdepth {

// Simulates `sequences` takes of `seconds` under root/sim and builds root/ds from them
// (gap 30 ms for more frames of a short take, the given frame stride). Returns root/ds.
inline std::filesystem::path BuildSimulatedTestDataset(const std::filesystem::path& root,
                                                       int sequences, double seconds, uint64_t seed,
                                                       int frame_stride) {
  namespace fs = std::filesystem;
  SimulateOptions sim;
  sim.seed = seed;
  sim.seconds = seconds;
  sim.sequences = sequences;
  Simulate(root / "sim", sim);
  std::vector<DatasetPair> pairs;
  for (int k = 0; k < sequences; ++k) {
    const fs::path seq = root / "sim" / SimulatedSequenceName(k);
    WriteTrueAlignment(seq);
    pairs.push_back({seq / "lq", seq / "hq", seq / "alignment.json", seq / "truth" / "mask"});
  }
  BuildDatasetOptions options;
  options.mask_source = MaskSource::kFolder;
  // Dense, smooth targets from the point warp's splats (the tests were tuned on them).
  options.ground_truth.warp.method = WarpMethod::kPoints;
  options.ground_truth.warp.splat_radius = 1;
  options.max_gap_s = 0.03;
  options.frame_stride = frame_stride;
  BuildDataset(pairs, root / "ds", options);
  return root / "ds";
}

}  // namespace pairdepth
