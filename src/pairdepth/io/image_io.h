#pragma once
// Reading and writing the images of a recording.
//
// Depth in memory is CV_32FC1 metres, NaN-free, 0 = no measurement. On disk it is a
// single-channel 16-bit PNG holding depth / depth_unit_m (0 = none).
// Colour in memory is CV_8UC3 in OpenCV's BGR order.
// Every failure is an InputError naming the file and what is wrong.

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

namespace pairdepth {

// Reads a 16-bit single-channel PNG as CV_16UC1. Rejects missing, truncated or corrupt
// files and 8-bit or multi-channel images.
cv::Mat ReadDepthPng16(const std::filesystem::path& path);

// Reads a depth PNG and converts to metres (value * depth_unit_m; 0 stays 0).
cv::Mat ReadDepthMeters(const std::filesystem::path& path, double depth_unit_m);

// Reads a PNG or JPEG colour image as CV_8UC3 BGR (grey and BGRA are converted; 16-bit
// colour is scaled to 8 bits). Rejects missing, truncated and corrupt files.
cv::Mat ReadColorImage(const std::filesystem::path& path);

// Reads a colour image as 8-bit grey, reduced by `reduction` (1, 2, 4 or 8; JPEGs are
// decoded directly at the reduced size, which is much faster than decoding and resizing).
// The result is about ceil(size / reduction). Same checks as ReadColorImage.
cv::Mat ReadGrayImage(const std::filesystem::path& path, int reduction = 1);

// Converts metres to the on-disk uint16 unit, rounding to nearest. Depth that does not fit
// (> 65535 units) throws CheckError: choose a larger depth unit. NaN/negative throw too.
cv::Mat DepthMetersToUnits(const cv::Mat& depth_m, double depth_unit_m);

// Writes CV_16UC1 (or CV_32FC1 metres, converted with depth_unit_m) as a 16-bit PNG,
// atomically (temp + rename).
void WriteDepthPng16(const std::filesystem::path& path, const cv::Mat& depth_units, bool overwrite);
void WriteDepthMetersPng16(const std::filesystem::path& path, const cv::Mat& depth_m,
                           double depth_unit_m, bool overwrite);

// ReadColorImage of an image file held in memory (a container's JPEG frame), decoded the
// same way (so a frame read from the container equals it read after `convert`).
// `extension` ".png", ".jpg" or ".jpeg"; `where` names it in messages.
cv::Mat DecodeColorImage(const std::string& bytes, const std::string& extension,
                         const std::string& where);

// Writes a CV_8UC3/CV_8UC1 image as PNG or JPEG (chosen by extension), atomically
// (temp + rename; no fsync, see WriteFileAtomic).
void WriteImage(const std::filesystem::path& path, const cv::Mat& image, bool overwrite);

// Checks that the file is a complete PNG or JPEG (PNG: signature and final IEND chunk;
// JPEG: SOI marker and EOI near the end) without decoding. Returns "" or the problem.
std::string CheckImageFileComplete(const std::string& bytes, const std::string& extension);

}  // namespace pairdepth
