#include "pairdepth/exe/command.h"

namespace pairdepth {

void AddRecordingReaderOptions(OptionsBinder& binder, RecordingReaderOptions* options) {
  binder.Add("from", &options->format,
             "Input layout: auto (detect), native, tum, open3d, k4a (Azure Kinect / Orbbec .mkv), "
             "rosbag (ROS 1 .bag) or stray (Stray Scanner folder)");
  binder.Add("intrinsics", &options->intrinsics,
             "Camera JSON for TUM/Open3D input (our camera object or an Open3D "
             "PinholeCameraIntrinsic)");
  binder.Add("tum-preset", &options->tum_preset,
             "TUM intrinsics when no --intrinsics: auto (from a freiburgN folder name), fr1, "
             "fr2, fr3 or ros");
  binder.Add("depth-scale", &options->depth_scale,
             "Depth PNG units per metre; 0 = the format's default (TUM 5000, Open3D 1000)");
  binder.Add("max-dt", &options->max_dt_s,
             "TUM: largest colour/depth time difference of a pair, seconds");
  binder.Add("fps", &options->fps, "Open3D folders: frame rate giving timestamps i / fps");
  binder.Add("sensor", &options->sensor, "Sensor name to record (default: the format's)");
  binder.Add("depth-topic", &options->depth_topic,
             "ROS bags: the depth image topic (default: found when unambiguous)");
  binder.Add("color-topic", &options->color_topic,
             "ROS bags: the colour image topic (default: found when unambiguous)");
}

}  // namespace pairdepth
