// libFuzzer target for the ROS bag reader's pure decisions: topic classification and choice
// (ClassifyRosImageTopic, PreferColorTopicsFor, ChooseTopic), the CameraInfo topic of an
// image topic, the CompressedImage format parser and CameraInfo -> camera.
//
// Input: text lines. Line 1 is the requested topic (may be empty); each further line is
// "topic<TAB>datatype<TAB>encoding-or-format". The bytes after a line "--" fill a CameraInfo
// (sizes, model name, coefficients) for CameraFromCameraInfo.
//
// Properties: a chosen topic is one of the candidates (the requested one when given, the
// only one otherwise); the colour preference returns a non-empty subset of its input; a
// CameraInfo topic ends in "/camera_info"; an accepted camera validates and has the
// CameraInfo's size. Only InputError is caught; anything else is a finding.

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "pairdepth/io/rosbag_reader.h"
#include "pairdepth/util/check.h"

namespace {

[[noreturn]] void Fail(const std::string& what) {
  std::fprintf(stderr, "fuzz_topic_selection: property failed: %s\n", what.c_str());
  std::abort();
}

std::vector<std::string> Split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    const size_t end = text.find(separator, start);
    parts.push_back(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return parts;
}

bool Contains(const std::vector<std::string>& items, const std::string& item) {
  return std::find(items.begin(), items.end(), item) != items.end();
}

void CheckChoice(const std::vector<std::string>& candidates, const std::string& requested) {
  std::string chosen;
  try {
    chosen = pairdepth::ChooseTopic(candidates, requested, "depth", "--depth-topic", "f.bag");
  } catch (const pairdepth::InputError&) {
    if (requested.empty() && candidates.size() == 1) Fail("rejected a single candidate");
    if (!requested.empty() && Contains(candidates, requested)) Fail("rejected a listed topic");
    return;
  }
  if (!Contains(candidates, chosen)) Fail("chose a topic that is no candidate: " + chosen);
  if (!requested.empty() && chosen != requested) Fail("chose another topic than requested");
  if (requested.empty() && candidates.size() != 1) Fail("chose among several without a request");
}

void CheckCamera(const std::string& bytes) {
  pairdepth::CameraInfoFields fields;
  size_t at = 0;
  auto take = [&](void* out, size_t n) {
    if (at + n > bytes.size()) return false;
    std::memcpy(out, bytes.data() + at, n);
    at += n;
    return true;
  };
  uint16_t w = 0, h = 0;
  uint8_t model = 0, count = 0, flags = 0;
  if (!take(&w, 2) || !take(&h, 2) || !take(&model, 1) || !take(&count, 1) || !take(&flags, 1)) {
    return;
  }
  static const char* kModels[] = {"plumb_bob",
                                  "rational_polynomial",
                                  "",
                                  "none",
                                  "Brown Conrady",
                                  "Inverse Brown Conrady",
                                  "Modified Brown Conrady",
                                  "equidistant"};
  fields.width = w;
  fields.height = h;
  fields.distortion_model = kModels[model % 8];
  fields.binning_x = flags & 1 ? 2 : 0;
  fields.roi_width = flags & 2 ? w / 2u : 0;
  fields.roi_height = flags & 2 ? h / 2u : 0;
  for (double& k : fields.k) {
    if (!take(&k, sizeof(double))) break;
  }
  for (double& p : fields.p) {
    if (!take(&p, sizeof(double))) break;
  }
  for (int i = 0; i < count % 16; ++i) {
    double d = 0.0;
    if (!take(&d, sizeof(double))) break;
    fields.d.push_back(d);
  }
  pairdepth::PinholeCamera camera;
  try {
    camera = pairdepth::CameraFromCameraInfo(fields, (flags & 4) != 0, "camera_info");
  } catch (const pairdepth::InputError&) {
    return;
  }
  if (!camera.Validate().empty()) Fail("accepted an invalid camera: " + camera.Validate());
  if (camera.width != static_cast<int>(w) || camera.height != static_cast<int>(h)) {
    Fail("camera size differs from the CameraInfo's");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text(reinterpret_cast<const char*>(data), size);
  std::string camera_bytes;
  const size_t marker = text.find("\n--\n");
  if (marker != std::string::npos) {
    camera_bytes = text.substr(marker + 4);
    text.resize(marker);
  }
  const std::vector<std::string> lines = Split(text, '\n');
  const std::string requested = lines.empty() ? "" : lines.front();
  std::vector<std::string> depth, color;
  for (size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> fields = Split(lines[i], '\t');
    const std::string& topic = fields[0];
    const std::string datatype = fields.size() > 1 ? fields[1] : "";
    const std::string encoding = fields.size() > 2 ? fields[2] : "";
    const auto kind = pairdepth::ClassifyRosImageTopic(topic, datatype, encoding);
    if (kind == pairdepth::RosImageKind::kDepth && !Contains(depth, topic)) depth.push_back(topic);
    if (kind == pairdepth::RosImageKind::kColor && !Contains(color, topic)) color.push_back(topic);
    const std::string info = pairdepth::CameraInfoTopicFor(topic);
    if (info.size() < 12 || info.compare(info.size() - 12, 12, "/camera_info") != 0) {
      Fail("camera_info topic of " + topic + " is " + info);
    }
    (void)pairdepth::IsRectifiedImageTopic(topic);
    (void)pairdepth::ParseCompressedFormat(encoding);
    std::string prefix, stream;
    int sensor = 0;
    if (pairdepth::ParseRealSenseImageTopic(topic, &prefix, &stream, &sensor) &&
        topic.compare(0, prefix.size(), prefix) != 0) {
      Fail("RealSense stream prefix is not a prefix of " + topic);
    }
  }
  CheckChoice(depth, requested);
  CheckChoice(color, requested);
  if (!depth.empty() && !color.empty()) {
    const auto preferred = pairdepth::PreferColorTopicsFor(depth.front(), color);
    if (preferred.empty()) Fail("colour preference dropped every candidate");
    for (const auto& topic : preferred) {
      if (!Contains(color, topic)) Fail("colour preference invented " + topic);
    }
  }
  CheckCamera(camera_bytes);
  return 0;
}
