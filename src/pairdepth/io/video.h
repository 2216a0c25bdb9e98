#pragma once
// A small wrapper over FFmpeg's libraries (libavformat, libavcodec, libswscale) for the
// container readers (k4a_reader.cc, stray_reader.cc): open a file, walk or seek its packets,
// decode video packets to BGR. FFmpeg's types stay in video.cc (pimpl), so no header of io/
// includes FFmpeg's.
//
// None of these classes is thread-safe; a FrameSource that shares one between threads
// guards it with a mutex. Errors are InputError "<file>: <stream>: <problem>" (a corrupt,
// truncated or unreadable file is bad input, never a crash).
//
// The writers at the end (MatroskaWriter, VideoFileWriter) exist for tests and benchmarks,
// which build their own small recordings with the same libraries.

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace pairdepth {

// A FOURCC as a 32-bit little-endian tag (FFmpeg's MKTAG): Fourcc("b16g").
constexpr uint32_t Fourcc(const char (&code)[5]) {
  return static_cast<uint32_t>(static_cast<unsigned char>(code[0])) |
         (static_cast<uint32_t>(static_cast<unsigned char>(code[1])) << 8) |
         (static_cast<uint32_t>(static_cast<unsigned char>(code[2])) << 16) |
         (static_cast<uint32_t>(static_cast<unsigned char>(code[3])) << 24);
}
// "b16g" for Fourcc("b16g"); non-printable bytes as "\xNN".
std::string FourccToString(uint32_t tag);

enum class MediaStreamType { kVideo, kAttachment, kOther };

struct MediaStreamInfo {
  int index = 0;
  MediaStreamType type = MediaStreamType::kOther;
  std::string codec_name;    // FFmpeg's name: "mjpeg", "rawvideo", "h264", "none"
  uint32_t codec_tag = 0;    // FOURCC of a V_MS/VFW/FOURCC track (0 when there is none)
  std::string pixel_format;  // raw video's pixel format name ("gray16be"), else ""
  int width = 0;
  int height = 0;
  int64_t time_base_num = 0;  // seconds per pts unit = num / den
  int64_t time_base_den = 1;
  double frame_rate = 0.0;  // frames/s from the container's default duration; 0 unknown
  std::map<std::string, std::string> metadata;  // tags ("title" = Matroska track name)
  std::string attachment_data;                  // an attachment's bytes (Matroska attachments)

  // Converts a pts of this stream to nanoseconds.
  int64_t PtsToNs(int64_t pts) const;
};

struct MediaPacket {
  int stream = -1;
  int64_t pts = 0;   // in the stream's time base; INT64_MIN when the container has none
  int64_t dts = 0;   // decoding timestamp (what MP4's seek index uses); INT64_MIN if none
  int64_t pos = -1;  // byte position in the file (-1 unknown)
  bool keyframe = false;
  std::vector<uint8_t> data;
};

// An open container file (a demuxer).
class MediaFile {
 public:
  // Opens `file` with FFmpeg's demuxer; `probe_streams` runs FFmpeg's stream probing
  // (needed for MP4's decoder parameters; Matroska's header has everything). Throws
  // InputError "<file>: cannot be read as a media file: <FFmpeg's reason>".
  explicit MediaFile(const std::filesystem::path& file, bool probe_streams = false);
  ~MediaFile();
  MediaFile(const MediaFile&) = delete;
  MediaFile& operator=(const MediaFile&) = delete;

  const std::filesystem::path& path() const;
  std::string format_name() const;  // "matroska,webm", "mov,mp4,m4a,3gp,3g2,mj2"
  const std::vector<MediaStreamInfo>& streams() const;
  // Container-level (global) tags.
  const std::map<std::string, std::string>& metadata() const;

  // Makes the demuxer drop every stream but these (IR, IMU), so that reading skips them.
  void SetStreamsToRead(const std::vector<int>& streams);

  // Reads the next packet of any stream into *packet; false at the end of the file.
  // Throws InputError naming the file and FFmpeg's reason on a read error other than the
  // end (corrupt data).
  bool ReadPacket(MediaPacket* packet);
  // Seeks so that reading continues at the keyframe at or before `pts` of `stream` (the
  // container's seek index: Matroska's block timestamps, MP4's decoding timestamps).
  // Throws InputError when the demuxer cannot seek there.
  void SeekBackward(int stream, int64_t pts);

 private:
  friend class VideoDecoder;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Decodes the packets of one video stream to CV_8UC3 BGR through libavcodec and swscale.
// Owns a copy of the stream's codec parameters, so it can outlive the MediaFile and several
// decoders of one stream can run in different threads.
class VideoDecoder {
 public:
  // Throws InputError "<file>: <label>: no decoder for codec ..." when FFmpeg has none.
  VideoDecoder(const MediaFile& file, int stream, const std::string& label);
  ~VideoDecoder();
  VideoDecoder(const VideoDecoder&) = delete;
  VideoDecoder& operator=(const VideoDecoder&) = delete;

  // Sends one packet (empty data = flush at the end) and appends every frame that comes
  // out to *frames as (pts, BGR image). Throws InputError "<file>: <label>: <what>: cannot
  // decode: <reason>" for corrupt data; `what` names the frame in the message.
  void Decode(const MediaPacket& packet, const std::string& what,
              std::vector<std::pair<int64_t, cv::Mat>>* frames);
  // Decodes a packet that holds one whole picture (intra-only codecs: MJPEG) to BGR.
  cv::Mat DecodeOne(const MediaPacket& packet, const std::string& what);
  // Drops buffered state after a seek.
  void Flush();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Converts one raw picture (`pixel_format` an FFmpeg name: "nv12", "yuyv422", "bgra",
// "gray16be", ...) of width x height to BGR with swscale; `bytes` must hold exactly one
// picture (InputError naming `what` otherwise).
cv::Mat RawPictureToBgr(const std::string& pixel_format, int width, int height,
                        const uint8_t* bytes, size_t size, const std::string& what);

// --- Writers for tests and benchmarks ---

// Writes a Matroska file with FFmpeg's muxer: video tracks of any FOURCC in the VfW
// layout (V_MS/VFW/FOURCC + BITMAPINFOHEADER, as k4arecorder writes them), tags on the
// file and on tracks, and attachments. Timestamps are in nanoseconds (FFmpeg's muxer
// stores milliseconds).
class MatroskaWriter {
 public:
  explicit MatroskaWriter(const std::filesystem::path& file);
  ~MatroskaWriter();
  MatroskaWriter(const MatroskaWriter&) = delete;
  MatroskaWriter& operator=(const MatroskaWriter&) = delete;

  // Adds a VfW video track; returns its index. `bits_per_pixel` goes into the header.
  int AddVideoTrack(const std::string& name, uint32_t fourcc, int width, int height,
                    int bits_per_pixel, double frame_rate,
                    const std::map<std::string, std::string>& tags = {});
  void AddAttachment(const std::string& filename, const std::string& mimetype,
                     const std::string& data, const std::map<std::string, std::string>& tags = {});
  void SetTag(const std::string& key, const std::string& value);
  // Writes the header; called by the first WritePacket at the latest.
  void Start();
  void WritePacket(int track, int64_t timestamp_ns, const uint8_t* data, size_t size);
  void Finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Encodes BGR frames to a video file (e.g. an .mp4 with the "mpeg4" encoder) at a fixed
// frame rate with a keyframe every `gop` frames.
class VideoFileWriter {
 public:
  VideoFileWriter(const std::filesystem::path& file, const std::string& encoder, int width,
                  int height, double frame_rate, int gop);
  ~VideoFileWriter();
  VideoFileWriter(const VideoFileWriter&) = delete;
  VideoFileWriter& operator=(const VideoFileWriter&) = delete;
  void Write(const cv::Mat& bgr);
  void Finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pairdepth
