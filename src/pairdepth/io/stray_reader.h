#pragma once
// Stray Scanner's export folder (the iPhone/iPad LiDAR app): depth/NNNNNN.png (uint16
// millimetres at the LiDAR's 256x192), confidence/NNNNNN.png (0, 1, 2), rgb.mp4 (the
// colour video, decoded with FFmpeg), camera_matrix.csv (the colour camera's 3x3 K),
// odometry.csv (timestamp, frame, pose per frame). Depth and colour have different
// resolutions and are two cameras of one sensor (registered up to scale).

#include <filesystem>

#include "pairdepth/io/readers.h"
#include "pairdepth/io/recording.h"

namespace pairdepth {

Recording ReadStrayRecording(const std::filesystem::path& folder,
                             const RecordingReaderOptions& options);

}  // namespace pairdepth
