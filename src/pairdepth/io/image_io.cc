#include "pairdepth/io/image_io.h"

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "pairdepth/util/check.h"
#include "pairdepth/util/files.h"
#include "pairdepth/util/strings.h"

namespace fs = std::filesystem;

namespace pairdepth {
namespace {

std::string Extension(const fs::path& path) { return ToLower(path.extension().string()); }

std::string DescribeType(const cv::Mat& image) {
  const int depth = image.depth();
  const char* bits = depth == CV_8U    ? "8-bit"
                     : depth == CV_16U ? "16-bit"
                     : depth == CV_32F ? "32-bit float"
                                       : "unusual bit depth";
  return std::string(bits) + " " + std::to_string(image.channels()) + "-channel";
}

// Reads the file, checks it is complete, decodes it with `flags`.
// Decodes a complete PNG/JPEG held in memory; `where` names it in messages.
cv::Mat DecodeBytes(const std::string& bytes, const std::string& ext, const std::string& where,
                    int flags) {
  if (bytes.empty()) {
    THROW_INPUT_ERROR << where << ": file is empty";
  }
  const std::string problem = CheckImageFileComplete(bytes, ext);
  if (!problem.empty()) {
    THROW_INPUT_ERROR << where << ": " << problem;
  }
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat image;
  try {
    image = cv::imdecode(buffer, flags);
  } catch (const cv::Exception& error) {
    THROW_INPUT_ERROR << where << ": cannot decode image (" << error.err << ")";
  }
  if (image.empty()) {
    THROW_INPUT_ERROR << where << ": corrupt or unreadable image";
  }
  return image;
}

cv::Mat ReadAndDecode(const fs::path& path, int flags) {
  const std::string ext = Extension(path);
  if (ext != ".png" && ext != ".jpg" && ext != ".jpeg") {
    THROW_INPUT_ERROR << path.string() << ": unsupported image type '" << ext
                      << "' (expected .png, .jpg or .jpeg)";
  }
  return DecodeBytes(ReadTextFile(path, 512u << 20), ext, path.string(), flags);
}

// 8-bit BGR from what imdecode gave (16-bit scaled down, grey and BGRA converted).
cv::Mat ToColor8(cv::Mat image, const std::string& where) {
  if (image.depth() == CV_16U) {
    image.convertTo(image, CV_8U, 1.0 / 257.0);
  } else if (image.depth() != CV_8U) {
    THROW_INPUT_ERROR << where << ": colour image is " << DescribeType(image) << "; expected 8-bit";
  }
  switch (image.channels()) {
    case 1:
      cv::cvtColor(image, image, cv::COLOR_GRAY2BGR);
      break;
    case 3:
      break;
    case 4:
      cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
      break;
    default:
      THROW_INPUT_ERROR << where << ": colour image has " << image.channels()
                        << " channels; expected 1, 3 or 4";
  }
  return image;
}

}  // namespace

std::string CheckImageFileComplete(const std::string& bytes, const std::string& extension) {
  const std::string ext = ToLower(extension);
  if (ext == ".png") {
    static const std::string kSignature("\x89PNG\r\n\x1a\n", 8);
    if (bytes.compare(0, kSignature.size(), kSignature) != 0) {
      return "not a PNG file (bad signature)";
    }
    // The last chunk is IEND: length 0, type "IEND", CRC; 12 bytes.
    if (bytes.size() < 8 + 12 || bytes.compare(bytes.size() - 8, 4, "IEND") != 0) {
      return "truncated PNG (the file ends before its IEND chunk)";
    }
    return "";
  }
  if (ext == ".jpg" || ext == ".jpeg") {
    if (bytes.size() < 4 || static_cast<unsigned char>(bytes[0]) != 0xFF ||
        static_cast<unsigned char>(bytes[1]) != 0xD8) {
      return "not a JPEG file (no SOI marker)";
    }
    // Some writers pad after EOI; look for it in the last 64 bytes.
    const size_t first = bytes.size() > 66 ? bytes.size() - 66 : 2;
    for (size_t i = first; i + 1 < bytes.size(); ++i) {
      if (static_cast<unsigned char>(bytes[i]) == 0xFF &&
          static_cast<unsigned char>(bytes[i + 1]) == 0xD9) {
        return "";
      }
    }
    return "truncated JPEG (no end-of-image marker)";
  }
  return "unsupported image type '" + ext + "'";
}

cv::Mat ReadDepthPng16(const fs::path& path) {
  if (Extension(path) != ".png") {
    THROW_INPUT_ERROR << path.string()
                      << ": depth must be a 16-bit PNG (lossy formats corrupt depth)";
  }
  cv::Mat depth = ReadAndDecode(path, cv::IMREAD_UNCHANGED);
  if (depth.type() != CV_16UC1) {
    THROW_INPUT_ERROR << path.string() << ": depth image is " << DescribeType(depth)
                      << "; expected a 16-bit single-channel PNG";
  }
  return depth;
}

cv::Mat ReadDepthMeters(const fs::path& path, double depth_unit_m) {
  THROW_CHECK_GT(depth_unit_m, 0.0);
  const cv::Mat units = ReadDepthPng16(path);
  cv::Mat depth_m;
  units.convertTo(depth_m, CV_32F, depth_unit_m);
  return depth_m;
}

cv::Mat ReadColorImage(const fs::path& path) {
  return ToColor8(ReadAndDecode(path, cv::IMREAD_UNCHANGED), path.string());
}

cv::Mat DecodeColorImage(const std::string& bytes, const std::string& extension,
                         const std::string& where) {
  return ToColor8(DecodeBytes(bytes, ToLower(extension), where, cv::IMREAD_UNCHANGED), where);
}

cv::Mat ReadGrayImage(const fs::path& path, int reduction) {
  int flags = cv::IMREAD_GRAYSCALE;
  switch (reduction) {
    case 1:
      break;
    case 2:
      flags = cv::IMREAD_REDUCED_GRAYSCALE_2;
      break;
    case 4:
      flags = cv::IMREAD_REDUCED_GRAYSCALE_4;
      break;
    case 8:
      flags = cv::IMREAD_REDUCED_GRAYSCALE_8;
      break;
    default:
      THROW_CHECK_MSG(false, "reduction must be 1, 2, 4 or 8, not " << reduction);
  }
  // Grey decoding maps 16-bit images to 8 bits itself.
  return ReadAndDecode(path, flags);
}

cv::Mat DepthMetersToUnits(const cv::Mat& depth_m, double depth_unit_m) {
  THROW_CHECK_EQ(depth_m.type(), CV_32FC1);
  THROW_CHECK_GT(depth_unit_m, 0.0);
  cv::Mat units(depth_m.size(), CV_16UC1);
  for (int y = 0; y < depth_m.rows; ++y) {
    const float* in = depth_m.ptr<float>(y);
    uint16_t* out = units.ptr<uint16_t>(y);
    for (int x = 0; x < depth_m.cols; ++x) {
      const float d = in[x];
      THROW_CHECK_MSG(std::isfinite(d) && d >= 0.0f, "depth must be finite and >= 0, got "
                                                         << d << " at (" << x << ", " << y << ")");
      // Test the rounded value, not d against 65535 * unit: the float nearest that depth
      // (what ReadDepthMeters returns for 65535) may lie a hair above it and still fits.
      const double rounded = std::round(static_cast<double>(d) / depth_unit_m);
      THROW_CHECK_MSG(rounded <= 65535.0, "depth " << d << " m does not fit 16 bits in units of "
                                                   << depth_unit_m << " m");
      out[x] = static_cast<uint16_t>(rounded);
    }
  }
  return units;
}

void WriteImage(const fs::path& path, const cv::Mat& image, bool overwrite) {
  THROW_CHECK(!image.empty());
  const std::string ext = Extension(path);
  std::vector<int> params;
  if (ext == ".png") {
    // Level 1 for 16-bit depth: 30% faster than 3 for 10% more bytes, and a pipeline
    // writes tens of thousands of depth frames.
    params = {cv::IMWRITE_PNG_COMPRESSION, image.depth() == CV_16U ? 1 : 3};
  } else if (ext == ".jpg" || ext == ".jpeg") {
    params = {cv::IMWRITE_JPEG_QUALITY, 95};
  } else {
    THROW_CHECK_MSG(false, "unsupported image extension " << ext);
  }
  std::vector<uchar> encoded;
  THROW_CHECK_MSG(cv::imencode(ext, image, encoded, params), "cannot encode " << path.string());
  WriteFileAtomic(path, std::string(encoded.begin(), encoded.end()), overwrite, /*sync=*/false);
}

void WriteDepthPng16(const fs::path& path, const cv::Mat& depth_units, bool overwrite) {
  THROW_CHECK_EQ(depth_units.type(), CV_16UC1);
  THROW_CHECK_EQ(Extension(path), std::string(".png"));
  WriteImage(path, depth_units, overwrite);
}

void WriteDepthMetersPng16(const fs::path& path, const cv::Mat& depth_m, double depth_unit_m,
                           bool overwrite) {
  WriteDepthPng16(path, DepthMetersToUnits(depth_m, depth_unit_m), overwrite);
}

}  // namespace pairdepth
