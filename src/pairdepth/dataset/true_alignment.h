#pragma once
// For tests and evaluation programs (they link pairdepth_sim; the dataset library does
// not): a simulated take's alignment.json from the simulator's truth, as if align had
// found it exactly.

#include <filesystem>

#include "pairdepth/alignment/alignment.h"
#include "pairdepth/io/recording.h"
#include "pairdepth/sim/simulator.h"
#include "pairdepth/util/json.h"

namespace pairdepth {

// Writes `out` (default: <sequence>/alignment.json) for the simulated take in `sequence`
// (its lq/, hq/ and truth.json) and returns the path.
inline std::filesystem::path WriteTrueAlignment(const std::filesystem::path& sequence,
                                                std::filesystem::path out = {}, bool force = true) {
  if (out.empty()) out = sequence / "alignment.json";
  const SimulationTruth truth = ReadSimulationTruth(sequence);
  const Recording lq = ReadNativeRecording(sequence / "lq");
  const Recording hq = ReadNativeRecording(sequence / "hq");
  WriteJsonFile(out, AlignmentToJson(KnownAlignment(lq, hq, truth.time_offset_s, truth.lq_from_hq)),
                force);
  return out;
}

}  // namespace pairdepth
