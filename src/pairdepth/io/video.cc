#include "pairdepth/io/video.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/dict.h>
#include <libavutil/error.h>
#include <libavutil/imgutils.h>
#include <libavutil/log.h>
#include <libavutil/pixdesc.h>
#include <libswscale/swscale.h>
}

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <mutex>

#include "pairdepth/util/check.h"

namespace pairdepth {
namespace {

std::string AvError(int code) {
  char buffer[AV_ERROR_MAX_STRING_SIZE] = {0};
  av_strerror(code, buffer, sizeof(buffer));
  return buffer;
}

// FFmpeg prints to stderr by default; a command's output must stay one clear line, so its
// messages go to spdlog's debug level (visible with --log-level debug).
void ForwardAvLog(void* avcl, int level, const char* format, va_list args) {
  if (level > AV_LOG_WARNING || !spdlog::should_log(spdlog::level::debug)) return;
  char line[1024];
  int print_prefix = 1;
  av_log_format_line(avcl, level, format, args, line, sizeof(line), &print_prefix);
  std::string text(line);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  if (!text.empty()) spdlog::debug("ffmpeg: {}", text);
}

void InitFfmpegOnce() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_callback(ForwardAvLog); });
}

std::map<std::string, std::string> DictToMap(const AVDictionary* dict) {
  std::map<std::string, std::string> out;
  const AVDictionaryEntry* entry = nullptr;
  while ((entry = av_dict_get(dict, "", entry, AV_DICT_IGNORE_SUFFIX)) != nullptr) {
    out[entry->key] = entry->value;
  }
  return out;
}

struct PacketDeleter {
  void operator()(AVPacket* packet) const { av_packet_free(&packet); }
};
struct FrameDeleter {
  void operator()(AVFrame* frame) const { av_frame_free(&frame); }
};
struct CodecContextDeleter {
  void operator()(AVCodecContext* context) const { avcodec_free_context(&context); }
};
using PacketPtr = std::unique_ptr<AVPacket, PacketDeleter>;
using FramePtr = std::unique_ptr<AVFrame, FrameDeleter>;
using CodecContextPtr = std::unique_ptr<AVCodecContext, CodecContextDeleter>;

// The JPEG ("J") pixel formats are the plain ones at full range; swscale wants the plain
// format plus the range.
AVPixelFormat PlainFormat(AVPixelFormat format, bool* full_range) {
  switch (format) {
    case AV_PIX_FMT_YUVJ420P:
      *full_range = true;
      return AV_PIX_FMT_YUV420P;
    case AV_PIX_FMT_YUVJ422P:
      *full_range = true;
      return AV_PIX_FMT_YUV422P;
    case AV_PIX_FMT_YUVJ444P:
      *full_range = true;
      return AV_PIX_FMT_YUV444P;
    case AV_PIX_FMT_YUVJ440P:
      *full_range = true;
      return AV_PIX_FMT_YUV440P;
    case AV_PIX_FMT_YUVJ411P:
      *full_range = true;
      return AV_PIX_FMT_YUV411P;
    default:
      return format;
  }
}

// Converts planes of one picture to a new BGR image. `sws` is reused while the input
// format and size stay the same.
cv::Mat ConvertToBgr(SwsContext** sws, AVPixelFormat format, bool full_range, int colorspace,
                     int width, int height, const uint8_t* const planes[], const int strides[],
                     const std::string& what) {
  bool jpeg_range = false;
  const AVPixelFormat plain = PlainFormat(format, &jpeg_range);
  full_range = full_range || jpeg_range;
  if (format == AV_PIX_FMT_BGR24) {  // nothing to convert
    cv::Mat wrapped(height, width, CV_8UC3, const_cast<uint8_t*>(planes[0]),
                    static_cast<size_t>(strides[0]));
    return wrapped.clone();
  }
  *sws = sws_getCachedContext(*sws, width, height, plain, width, height, AV_PIX_FMT_BGR24,
                              SWS_BILINEAR, nullptr, nullptr, nullptr);
  if (*sws == nullptr) {
    THROW_INPUT_ERROR << what << ": cannot convert pixel format "
                      << (av_get_pix_fmt_name(format) ? av_get_pix_fmt_name(format) : "?")
                      << " to BGR";
  }
  const int space = (colorspace == AVCOL_SPC_BT709) ? SWS_CS_ITU709 : SWS_CS_DEFAULT;
  const int* coefficients = sws_getCoefficients(space);
  sws_setColorspaceDetails(*sws, coefficients, full_range ? 1 : 0,
                           sws_getCoefficients(SWS_CS_DEFAULT), 1, 0, 1 << 16, 1 << 16);
  cv::Mat out(height, width, CV_8UC3);
  uint8_t* dst[4] = {out.data, nullptr, nullptr, nullptr};
  int dst_stride[4] = {static_cast<int>(out.step), 0, 0, 0};
  const int rows = sws_scale(*sws, planes, strides, 0, height, dst, dst_stride);
  if (rows != height) THROW_INPUT_ERROR << what << ": pixel format conversion failed";
  return out;
}

}  // namespace

std::string FourccToString(uint32_t tag) {
  std::string out;
  for (int i = 0; i < 4; ++i) {
    const unsigned char c = static_cast<unsigned char>((tag >> (8 * i)) & 0xff);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char hex[8];
      std::snprintf(hex, sizeof(hex), "\\x%02x", c);
      out += hex;
    }
  }
  return out;
}

int64_t MediaStreamInfo::PtsToNs(int64_t pts) const {
  return av_rescale_q(pts,
                      AVRational{static_cast<int>(time_base_num), static_cast<int>(time_base_den)},
                      AVRational{1, 1000000000});
}

// --- MediaFile ---

struct MediaFile::Impl {
  std::filesystem::path path;
  AVFormatContext* context = nullptr;
  std::vector<MediaStreamInfo> streams;
  std::map<std::string, std::string> metadata;
  PacketPtr packet{av_packet_alloc()};

  ~Impl() {
    if (context != nullptr) avformat_close_input(&context);
  }
};

MediaFile::MediaFile(const std::filesystem::path& file, bool probe_streams)
    : impl_(std::make_unique<Impl>()) {
  InitFfmpegOnce();
  impl_->path = file;
  THROW_CHECK_NOTNULL(impl_->packet);
  if (!std::filesystem::is_regular_file(file)) {
    THROW_INPUT_ERROR << file.string() << ": no such file";
  }
  const int opened = avformat_open_input(&impl_->context, file.c_str(), nullptr, nullptr);
  if (opened < 0) {
    impl_->context = nullptr;  // freed by FFmpeg on failure
    THROW_INPUT_ERROR << file.string() << ": cannot be read as a media file: " << AvError(opened);
  }
  if (probe_streams) {
    const int probed = avformat_find_stream_info(impl_->context, nullptr);
    if (probed < 0) {
      THROW_INPUT_ERROR << file.string() << ": cannot read the streams: " << AvError(probed);
    }
  }
  AVFormatContext* context = impl_->context;
  // Keep a seek index entry for every keyframe of long recordings (FFmpeg's default of
  // 1 MiB halves the index past about 40 000 frames a stream).
  context->max_index_size = 1u << 28;
  impl_->metadata = DictToMap(context->metadata);
  for (unsigned i = 0; i < context->nb_streams; ++i) {
    const AVStream* stream = context->streams[i];
    const AVCodecParameters* par = stream->codecpar;
    MediaStreamInfo info;
    info.index = static_cast<int>(i);
    info.type = par->codec_type == AVMEDIA_TYPE_VIDEO        ? MediaStreamType::kVideo
                : par->codec_type == AVMEDIA_TYPE_ATTACHMENT ? MediaStreamType::kAttachment
                                                             : MediaStreamType::kOther;
    info.codec_name = avcodec_get_name(par->codec_id);
    info.codec_tag = par->codec_tag;
    if (par->codec_type == AVMEDIA_TYPE_VIDEO && par->codec_id == AV_CODEC_ID_RAWVIDEO) {
      const char* name = av_get_pix_fmt_name(static_cast<AVPixelFormat>(par->format));
      info.pixel_format = name != nullptr ? name : "";
    }
    info.width = par->width;
    info.height = par->height;
    info.time_base_num = stream->time_base.num;
    info.time_base_den = stream->time_base.den > 0 ? stream->time_base.den : 1;
    if (stream->avg_frame_rate.num > 0 && stream->avg_frame_rate.den > 0) {
      info.frame_rate = av_q2d(stream->avg_frame_rate);
    }
    info.metadata = DictToMap(stream->metadata);
    if (par->codec_type == AVMEDIA_TYPE_ATTACHMENT && par->extradata != nullptr &&
        par->extradata_size > 0) {
      info.attachment_data.assign(reinterpret_cast<const char*>(par->extradata),
                                  static_cast<size_t>(par->extradata_size));
    }
    impl_->streams.push_back(std::move(info));
  }
}

MediaFile::~MediaFile() = default;

const std::filesystem::path& MediaFile::path() const { return impl_->path; }

std::string MediaFile::format_name() const {
  return impl_->context->iformat != nullptr && impl_->context->iformat->name != nullptr
             ? impl_->context->iformat->name
             : "";
}

const std::vector<MediaStreamInfo>& MediaFile::streams() const { return impl_->streams; }

const std::map<std::string, std::string>& MediaFile::metadata() const { return impl_->metadata; }

void MediaFile::SetStreamsToRead(const std::vector<int>& streams) {
  AVFormatContext* context = impl_->context;
  for (unsigned i = 0; i < context->nb_streams; ++i) {
    const bool wanted =
        std::find(streams.begin(), streams.end(), static_cast<int>(i)) != streams.end();
    context->streams[i]->discard = wanted ? AVDISCARD_DEFAULT : AVDISCARD_ALL;
  }
}

bool MediaFile::ReadPacket(MediaPacket* out) {
  AVPacket* packet = impl_->packet.get();
  const int result = av_read_frame(impl_->context, packet);
  if (result == AVERROR_EOF) return false;
  if (result < 0) {
    THROW_INPUT_ERROR << impl_->path.string() << ": cannot read the data: " << AvError(result);
  }
  out->stream = packet->stream_index;
  out->pts = packet->pts != AV_NOPTS_VALUE ? packet->pts : packet->dts;
  if (out->pts == AV_NOPTS_VALUE) out->pts = INT64_MIN;
  out->dts = packet->dts != AV_NOPTS_VALUE ? packet->dts : out->pts;
  out->pos = packet->pos;
  out->keyframe = (packet->flags & AV_PKT_FLAG_KEY) != 0;
  out->data.assign(packet->data, packet->data + packet->size);
  av_packet_unref(packet);
  return true;
}

void MediaFile::SeekBackward(int stream, int64_t pts) {
  THROW_CHECK(stream >= 0 && stream < static_cast<int>(impl_->streams.size()));
  const int result = av_seek_frame(impl_->context, stream, pts, AVSEEK_FLAG_BACKWARD);
  if (result < 0) {
    THROW_INPUT_ERROR << impl_->path.string() << ": stream " << stream << ": cannot seek to " << pts
                      << ": " << AvError(result);
  }
}

// --- VideoDecoder ---

struct VideoDecoder::Impl {
  std::string prefix;  // "<file>: <label>"
  CodecContextPtr codec;
  FramePtr frame{av_frame_alloc()};
  PacketPtr packet{av_packet_alloc()};
  SwsContext* sws = nullptr;

  ~Impl() { sws_freeContext(sws); }

  cv::Mat FrameToBgr(const std::string& what) {
    return ConvertToBgr(&sws, static_cast<AVPixelFormat>(frame->format),
                        frame->color_range == AVCOL_RANGE_JPEG, frame->colorspace, frame->width,
                        frame->height, frame->data, frame->linesize, prefix + ": " + what);
  }
};

VideoDecoder::VideoDecoder(const MediaFile& file, int stream, const std::string& label)
    : impl_(std::make_unique<Impl>()) {
  InitFfmpegOnce();
  THROW_CHECK(stream >= 0 && stream < static_cast<int>(file.streams().size()));
  THROW_CHECK(impl_->frame != nullptr && impl_->packet != nullptr);
  impl_->prefix = file.path().string() + ": " + label;
  const AVCodecParameters* par = file.impl_->context->streams[stream]->codecpar;
  const AVCodec* codec = avcodec_find_decoder(par->codec_id);
  if (codec == nullptr) {
    THROW_INPUT_ERROR << impl_->prefix << ": no decoder for codec "
                      << avcodec_get_name(par->codec_id)
                      << (par->codec_tag != 0 ? " (FOURCC '" + FourccToString(par->codec_tag) + "')"
                                              : std::string());
  }
  impl_->codec.reset(avcodec_alloc_context3(codec));
  THROW_CHECK_NOTNULL(impl_->codec);
  int result = avcodec_parameters_to_context(impl_->codec.get(), par);
  if (result < 0)
    THROW_INPUT_ERROR << impl_->prefix << ": bad codec parameters: " << AvError(result);
  // One thread per decoder: the readers decode different frames in parallel instead.
  impl_->codec->thread_count = 1;
  result = avcodec_open2(impl_->codec.get(), codec, nullptr);
  if (result < 0) {
    THROW_INPUT_ERROR << impl_->prefix << ": cannot open the " << codec->name
                      << " decoder: " << AvError(result);
  }
}

VideoDecoder::~VideoDecoder() = default;

void VideoDecoder::Decode(const MediaPacket& in, const std::string& what,
                          std::vector<std::pair<int64_t, cv::Mat>>* frames) {
  AVCodecContext* codec = impl_->codec.get();
  int result = 0;
  if (in.data.empty()) {
    result = avcodec_send_packet(codec, nullptr);
  } else {
    AVPacket* packet = impl_->packet.get();
    av_packet_unref(packet);
    result = av_new_packet(packet, static_cast<int>(in.data.size()));
    if (result < 0) THROW_INPUT_ERROR << impl_->prefix << ": " << what << ": out of memory";
    std::memcpy(packet->data, in.data.data(), in.data.size());
    packet->pts = in.pts == INT64_MIN ? AV_NOPTS_VALUE : in.pts;
    packet->dts = AV_NOPTS_VALUE;
    if (in.keyframe) packet->flags |= AV_PKT_FLAG_KEY;
    result = avcodec_send_packet(codec, packet);
    av_packet_unref(packet);
  }
  if (result < 0 && result != AVERROR_EOF) {
    THROW_INPUT_ERROR << impl_->prefix << ": " << what << ": cannot decode: " << AvError(result);
  }
  while (true) {
    result = avcodec_receive_frame(codec, impl_->frame.get());
    if (result == AVERROR(EAGAIN) || result == AVERROR_EOF) break;
    if (result < 0) {
      THROW_INPUT_ERROR << impl_->prefix << ": " << what << ": cannot decode: " << AvError(result);
    }
    const int64_t pts = impl_->frame->best_effort_timestamp != AV_NOPTS_VALUE
                            ? impl_->frame->best_effort_timestamp
                            : impl_->frame->pts;
    cv::Mat bgr = impl_->FrameToBgr(what);
    av_frame_unref(impl_->frame.get());
    frames->emplace_back(pts == AV_NOPTS_VALUE ? INT64_MIN : pts, std::move(bgr));
  }
}

cv::Mat VideoDecoder::DecodeOne(const MediaPacket& packet, const std::string& what) {
  std::vector<std::pair<int64_t, cv::Mat>> frames;
  Decode(packet, what, &frames);
  if (frames.empty()) {
    // Intra-only decoders return the picture at once; drain in case one buffers.
    MediaPacket flush;
    Decode(flush, what, &frames);
    avcodec_flush_buffers(impl_->codec.get());
  }
  if (frames.empty()) {
    THROW_INPUT_ERROR << impl_->prefix << ": " << what << ": cannot decode: no picture in "
                      << packet.data.size() << " bytes";
  }
  return frames.back().second;
}

void VideoDecoder::Flush() { avcodec_flush_buffers(impl_->codec.get()); }

cv::Mat RawPictureToBgr(const std::string& pixel_format, int width, int height,
                        const uint8_t* bytes, size_t size, const std::string& what) {
  InitFfmpegOnce();
  const AVPixelFormat format = av_get_pix_fmt(pixel_format.c_str());
  if (format == AV_PIX_FMT_NONE)
    THROW_INPUT_ERROR << what << ": unknown pixel format " << pixel_format;
  const int expected = av_image_get_buffer_size(format, width, height, 1);
  if (expected <= 0 || static_cast<size_t>(expected) != size) {
    THROW_INPUT_ERROR << what << ": " << size << " bytes, but a " << width << "x" << height << " "
                      << pixel_format << " picture has " << expected;
  }
  uint8_t* planes[4] = {nullptr, nullptr, nullptr, nullptr};
  int strides[4] = {0, 0, 0, 0};
  av_image_fill_arrays(planes, strides, bytes, format, width, height, 1);
  SwsContext* sws = nullptr;
  try {
    cv::Mat out = ConvertToBgr(&sws, format, false, AVCOL_SPC_UNSPECIFIED, width, height, planes,
                               strides, what);
    sws_freeContext(sws);
    return out;
  } catch (...) {
    sws_freeContext(sws);
    throw;
  }
}

// --- MatroskaWriter ---

struct MatroskaWriter::Impl {
  std::filesystem::path path;
  AVFormatContext* context = nullptr;
  std::vector<uint32_t> fourccs;  // per stream; 0 for attachments
  bool started = false;
  bool finished = false;

  ~Impl() {
    if (context != nullptr) {
      if (context->pb != nullptr) avio_closep(&context->pb);
      avformat_free_context(context);
    }
  }
};

MatroskaWriter::MatroskaWriter(const std::filesystem::path& file)
    : impl_(std::make_unique<Impl>()) {
  InitFfmpegOnce();
  impl_->path = file;
  const int result =
      avformat_alloc_output_context2(&impl_->context, nullptr, "matroska", file.c_str());
  THROW_CHECK_MSG(result >= 0 && impl_->context != nullptr, AvError(result));
}

MatroskaWriter::~MatroskaWriter() = default;

int MatroskaWriter::AddVideoTrack(const std::string& name, uint32_t fourcc, int width, int height,
                                  int bits_per_pixel, double frame_rate,
                                  const std::map<std::string, std::string>& tags) {
  THROW_CHECK(!impl_->started);
  AVStream* stream = avformat_new_stream(impl_->context, nullptr);
  THROW_CHECK_NOTNULL(stream);
  // Codec "none" keeps FFmpeg's muxer from choosing a native Matroska codec id (V_MJPEG),
  // so the track is written in the VfW layout with our FOURCC (set after init, see Start).
  stream->codecpar->codec_type = AVMEDIA_TYPE_VIDEO;
  stream->codecpar->codec_id = AV_CODEC_ID_NONE;
  stream->codecpar->width = width;
  stream->codecpar->height = height;
  stream->codecpar->bits_per_coded_sample = bits_per_pixel;
  stream->time_base = AVRational{1, 1000000000};
  if (frame_rate > 0) stream->avg_frame_rate = av_d2q(frame_rate, 1000000);
  av_dict_set(&stream->metadata, "title", name.c_str(), 0);
  for (const auto& [key, value] : tags)
    av_dict_set(&stream->metadata, key.c_str(), value.c_str(), 0);
  impl_->fourccs.push_back(fourcc);
  return stream->index;
}

void MatroskaWriter::AddAttachment(const std::string& filename, const std::string& mimetype,
                                   const std::string& data,
                                   const std::map<std::string, std::string>& tags) {
  THROW_CHECK(!impl_->started);
  AVStream* stream = avformat_new_stream(impl_->context, nullptr);
  THROW_CHECK_NOTNULL(stream);
  stream->codecpar->codec_type = AVMEDIA_TYPE_ATTACHMENT;
  stream->codecpar->codec_id = AV_CODEC_ID_BIN_DATA;
  stream->codecpar->extradata =
      static_cast<uint8_t*>(av_mallocz(data.size() + AV_INPUT_BUFFER_PADDING_SIZE));
  THROW_CHECK_NOTNULL(stream->codecpar->extradata);
  std::memcpy(stream->codecpar->extradata, data.data(), data.size());
  stream->codecpar->extradata_size = static_cast<int>(data.size());
  av_dict_set(&stream->metadata, "filename", filename.c_str(), 0);
  av_dict_set(&stream->metadata, "mimetype", mimetype.c_str(), 0);
  for (const auto& [key, value] : tags)
    av_dict_set(&stream->metadata, key.c_str(), value.c_str(), 0);
  impl_->fourccs.push_back(0);
}

void MatroskaWriter::SetTag(const std::string& key, const std::string& value) {
  THROW_CHECK(!impl_->started);
  av_dict_set(&impl_->context->metadata, key.c_str(), value.c_str(), 0);
}

void MatroskaWriter::Start() {
  if (impl_->started) return;
  impl_->started = true;
  AVFormatContext* context = impl_->context;
  int result = avio_open(&context->pb, impl_->path.c_str(), AVIO_FLAG_WRITE);
  THROW_CHECK_MSG(result >= 0, impl_->path.string() << ": " << AvError(result));
  result = avformat_init_output(context, nullptr);
  THROW_CHECK_MSG(result >= 0, AvError(result));
  for (unsigned i = 0; i < context->nb_streams; ++i) {
    if (impl_->fourccs[i] != 0) context->streams[i]->codecpar->codec_tag = impl_->fourccs[i];
  }
  result = avformat_write_header(context, nullptr);
  THROW_CHECK_MSG(result >= 0, AvError(result));
}

void MatroskaWriter::WritePacket(int track, int64_t timestamp_ns, const uint8_t* data,
                                 size_t size) {
  Start();
  THROW_CHECK(!impl_->finished);
  AVFormatContext* context = impl_->context;
  THROW_CHECK(track >= 0 && track < static_cast<int>(context->nb_streams));
  PacketPtr packet(av_packet_alloc());
  THROW_CHECK_NOTNULL(packet);
  THROW_CHECK_GE(av_new_packet(packet.get(), static_cast<int>(size)), 0);
  if (size > 0) std::memcpy(packet->data, data, size);
  packet->stream_index = track;
  packet->pts =
      av_rescale_q(timestamp_ns, AVRational{1, 1000000000}, context->streams[track]->time_base);
  packet->dts = packet->pts;
  packet->flags |= AV_PKT_FLAG_KEY;
  const int result = av_interleaved_write_frame(context, packet.get());
  THROW_CHECK_MSG(result >= 0, AvError(result));
}

void MatroskaWriter::Finish() {
  Start();
  if (impl_->finished) return;
  impl_->finished = true;
  THROW_CHECK_GE(av_write_trailer(impl_->context), 0);
  avio_closep(&impl_->context->pb);
}

// --- VideoFileWriter ---

struct VideoFileWriter::Impl {
  std::filesystem::path path;
  AVFormatContext* context = nullptr;
  AVStream* stream = nullptr;
  CodecContextPtr codec;
  FramePtr frame{av_frame_alloc()};
  PacketPtr packet{av_packet_alloc()};
  SwsContext* sws = nullptr;
  int64_t next_pts = 0;
  bool finished = false;

  ~Impl() {
    sws_freeContext(sws);
    if (context != nullptr) {
      if (context->pb != nullptr) avio_closep(&context->pb);
      avformat_free_context(context);
    }
  }

  void Drain() {
    while (true) {
      const int result = avcodec_receive_packet(codec.get(), packet.get());
      if (result == AVERROR(EAGAIN) || result == AVERROR_EOF) return;
      THROW_CHECK_MSG(result >= 0, AvError(result));
      av_packet_rescale_ts(packet.get(), codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      THROW_CHECK_GE(av_interleaved_write_frame(context, packet.get()), 0);
    }
  }
};

VideoFileWriter::VideoFileWriter(const std::filesystem::path& file, const std::string& encoder,
                                 int width, int height, double frame_rate, int gop)
    : impl_(std::make_unique<Impl>()) {
  InitFfmpegOnce();
  impl_->path = file;
  int result = avformat_alloc_output_context2(&impl_->context, nullptr, nullptr, file.c_str());
  THROW_CHECK_MSG(result >= 0 && impl_->context != nullptr, AvError(result));
  const AVCodec* codec = avcodec_find_encoder_by_name(encoder.c_str());
  THROW_CHECK_MSG(codec != nullptr, "no encoder " << encoder);
  impl_->stream = avformat_new_stream(impl_->context, nullptr);
  THROW_CHECK_NOTNULL(impl_->stream);
  impl_->codec.reset(avcodec_alloc_context3(codec));
  AVCodecContext* context = impl_->codec.get();
  THROW_CHECK_NOTNULL(context);
  const AVRational rate = av_d2q(frame_rate, 100000);
  context->width = width;
  context->height = height;
  context->time_base = av_inv_q(rate);
  context->framerate = rate;
  context->gop_size = gop;
  context->max_b_frames = 0;
  context->pix_fmt = AV_PIX_FMT_YUV420P;
  context->flags |= AV_CODEC_FLAG_QSCALE;
  context->global_quality = FF_QP2LAMBDA * 2;
  if (impl_->context->oformat->flags & AVFMT_GLOBALHEADER) {
    context->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  }
  result = avcodec_open2(context, codec, nullptr);
  THROW_CHECK_MSG(result >= 0, AvError(result));
  THROW_CHECK_GE(avcodec_parameters_from_context(impl_->stream->codecpar, context), 0);
  impl_->stream->time_base = context->time_base;
  result = avio_open(&impl_->context->pb, file.c_str(), AVIO_FLAG_WRITE);
  THROW_CHECK_MSG(result >= 0, AvError(result));
  result = avformat_write_header(impl_->context, nullptr);
  THROW_CHECK_MSG(result >= 0, AvError(result));
  AVFrame* frame = impl_->frame.get();
  frame->format = context->pix_fmt;
  frame->width = width;
  frame->height = height;
  THROW_CHECK_GE(av_frame_get_buffer(frame, 0), 0);
}

VideoFileWriter::~VideoFileWriter() = default;

void VideoFileWriter::Write(const cv::Mat& bgr) {
  THROW_CHECK(!impl_->finished);
  AVCodecContext* codec = impl_->codec.get();
  THROW_CHECK_EQ(bgr.type(), CV_8UC3);
  THROW_CHECK(bgr.cols == codec->width && bgr.rows == codec->height);
  AVFrame* frame = impl_->frame.get();
  THROW_CHECK_GE(av_frame_make_writable(frame), 0);
  impl_->sws =
      sws_getCachedContext(impl_->sws, bgr.cols, bgr.rows, AV_PIX_FMT_BGR24, bgr.cols, bgr.rows,
                           codec->pix_fmt, SWS_BILINEAR, nullptr, nullptr, nullptr);
  THROW_CHECK_NOTNULL(impl_->sws);
  const uint8_t* src[4] = {bgr.data, nullptr, nullptr, nullptr};
  const int src_stride[4] = {static_cast<int>(bgr.step), 0, 0, 0};
  sws_scale(impl_->sws, src, src_stride, 0, bgr.rows, frame->data, frame->linesize);
  frame->pts = impl_->next_pts++;
  THROW_CHECK_GE(avcodec_send_frame(codec, frame), 0);
  impl_->Drain();
}

void VideoFileWriter::Finish() {
  if (impl_->finished) return;
  impl_->finished = true;
  THROW_CHECK_GE(avcodec_send_frame(impl_->codec.get(), nullptr), 0);
  impl_->Drain();
  THROW_CHECK_GE(av_write_trailer(impl_->context), 0);
  avio_closep(&impl_->context->pb);
}

}  // namespace pairdepth
