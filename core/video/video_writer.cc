#include "core/video/video_writer.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include <algorithm>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>
#include <vector>

#include "core/common/log.h"

namespace aro {
namespace {

// x264 and the muxer print informational lines on every file
void QuietFfmpeg() {
  static std::once_flag once;
  std::call_once(once, [] { av_log_set_level(AV_LOG_ERROR); });
}

std::string AvError(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {0};
  av_strerror(code, buf, sizeof(buf));
  return buf;
}

}  // namespace

struct VideoWriter::Impl {
  std::string path, tmp_path, codec_name;
  int width = 0, height = 0;
  AVFormatContext* format = nullptr;
  AVCodecContext* encoder = nullptr;
  AVStream* stream = nullptr;
  AVFrame* frame = nullptr;
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;
  int64_t frames = 0;
  bool header_written = false;
  bool closed = false;

  // worker thread: frames queue up (at most kMaxQueued), buffers are reused
  static constexpr size_t kMaxQueued = 3;
  bool threaded = false;
  std::thread worker;
  std::mutex mutex;
  std::condition_variable changed;
  struct Pending {
    std::vector<uint8_t> rgb;
    bool bottom_up;
  };
  std::deque<Pending> queue;
  std::vector<std::vector<uint8_t>> spare;
  bool stopping = false;
  Status worker_status;

  ~Impl() {
    StopWorker();
    if (sws != nullptr) sws_freeContext(sws);
    av_packet_free(&packet);
    av_frame_free(&frame);
    avcodec_free_context(&encoder);
    if (format != nullptr) {
      if (format->pb != nullptr) avio_closep(&format->pb);
      avformat_free_context(format);
    }
    if (!closed && !tmp_path.empty()) std::remove(tmp_path.c_str());
  }

  void StopWorker() {
    if (!worker.joinable()) return;
    {
      std::lock_guard<std::mutex> lock(mutex);
      stopping = true;
    }
    changed.notify_all();
    worker.join();
  }

  void WorkerLoop() {
    std::unique_lock<std::mutex> lock(mutex);
    while (true) {
      changed.wait(lock, [this] { return stopping || !queue.empty(); });
      if (queue.empty()) return;  // stopping, all written
      Pending item = std::move(queue.front());
      queue.pop_front();
      bool failed = !worker_status.ok();
      lock.unlock();
      Status s = failed ? Status::Ok() : ConvertAndEncode(item.rgb.data(), item.bottom_up);
      lock.lock();
      if (!s.ok() && worker_status.ok()) worker_status = s;
      spare.push_back(std::move(item.rgb));
      changed.notify_all();
    }
  }

  Status ConvertAndEncode(const uint8_t* rgb, bool bottom_up) {
    int rc = av_frame_make_writable(frame);
    if (rc < 0) return MakeError("video: " + AvError(rc));
    // GL rows come bottom first: start at the last row with a negative stride
    int stride = width * 3;
    const uint8_t* src[1] = {rgb};
    int src_stride[1] = {stride};
    if (bottom_up) {
      src[0] = rgb + static_cast<size_t>(stride) * (height - 1);
      src_stride[0] = -stride;
    }
    sws_scale(sws, src, src_stride, 0, height, frame->data, frame->linesize);
    frame->pts = encoded++;
    return Encode(frame);
  }
  int64_t encoded = 0;

  // sends one frame (null: flush) and writes every packet that comes out
  Status Encode(AVFrame* in) {
    int rc = avcodec_send_frame(encoder, in);
    if (rc < 0) return MakeError("video: encoding failed: " + AvError(rc));
    while (true) {
      rc = avcodec_receive_packet(encoder, packet);
      if (rc == AVERROR(EAGAIN) || rc == AVERROR_EOF) break;
      if (rc < 0) return MakeError("video: encoding failed: " + AvError(rc));
      av_packet_rescale_ts(packet, encoder->time_base, stream->time_base);
      packet->stream_index = stream->index;
      rc = av_interleaved_write_frame(format, packet);
      av_packet_unref(packet);
      if (rc < 0) return MakeError("video: writing " + tmp_path + " failed: " + AvError(rc));
    }
    return Status::Ok();
  }
};

bool HaveX264() { return avcodec_find_encoder_by_name("libx264") != nullptr; }

VideoWriter::VideoWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

VideoWriter::~VideoWriter() {
  if (impl_ && !impl_->closed && impl_->header_written) {
    if (Status s = Close(); !s.ok()) spdlog::warn("{}", s.error());
  }
}

const std::string& VideoWriter::codec_name() const { return impl_->codec_name; }
int64_t VideoWriter::frames() const { return impl_->frames; }

Result<std::unique_ptr<VideoWriter>> VideoWriter::Open(const std::string& path,
                                                       const VideoOptions& options) {
  QuietFfmpeg();
  if (options.width < 2 || options.height < 2 || options.width % 2 || options.height % 2) {
    return MakeError("video: width and height must be even (yuv420p), got " +
                     std::to_string(options.width) + "x" + std::to_string(options.height));
  }
  if (!(options.fps > 0) || options.fps > 1000) return MakeError("video: fps must be in (0, 1000]");

  const AVCodec* codec = nullptr;
  if (options.codec == "auto" || options.codec == "libx264") {
    codec = avcodec_find_encoder_by_name("libx264");
    if (codec == nullptr && options.codec == "libx264") {
      return MakeError("video: this libavcodec has no libx264 encoder");
    }
  }
  if (codec == nullptr && (options.codec == "auto" || options.codec == "mpeg4")) {
    codec = avcodec_find_encoder(AV_CODEC_ID_MPEG4);
  }
  if (codec == nullptr) return MakeError("video: no encoder for codec '" + options.codec + "'");
  bool x264 = std::string(codec->name) == "libx264";

  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->codec_name = codec->name;
  impl->width = options.width;
  impl->height = options.height;
  // same folder and extension, so the rename is atomic and the muxer is the same
  size_t slash = path.find_last_of('/');
  size_t dot = path.find_last_of('.');
  std::string ext = (dot != std::string::npos && (slash == std::string::npos || dot > slash))
                        ? path.substr(dot) : ".mp4";
  impl->tmp_path = path + ".tmp" + ext;

  int rc = avformat_alloc_output_context2(&impl->format, nullptr, nullptr, path.c_str());
  if (rc < 0 || impl->format == nullptr) {
    rc = avformat_alloc_output_context2(&impl->format, nullptr, "mp4", path.c_str());
  }
  if (rc < 0 || impl->format == nullptr) return MakeError("video: no muxer: " + AvError(rc));

  impl->stream = avformat_new_stream(impl->format, nullptr);
  impl->encoder = avcodec_alloc_context3(codec);
  impl->frame = av_frame_alloc();
  impl->packet = av_packet_alloc();
  if (!impl->stream || !impl->encoder || !impl->frame || !impl->packet) {
    return MakeError("video: out of memory");
  }
  // 125/3 for a 125 Hz robot shown every third step; mpeg4 needs a
  // time base denominator below 2^16
  AVRational rate = av_d2q(options.fps, 60000);
  AVCodecContext* enc = impl->encoder;
  enc->width = options.width;
  enc->height = options.height;
  enc->pix_fmt = AV_PIX_FMT_YUV420P;
  enc->time_base = av_inv_q(rate);
  enc->framerate = rate;
  enc->gop_size = std::max(1, static_cast<int>(options.fps * 2));  // a keyframe every 2 s
  enc->max_b_frames = x264 ? 2 : 0;
  enc->thread_count = 0;
  if (impl->format->oformat->flags & AVFMT_GLOBALHEADER) enc->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  AVDictionary* codec_options = nullptr;
  int crf = std::clamp(options.crf, 0, 51);
  if (x264) {
    av_dict_set(&codec_options, "preset", options.preset.c_str(), 0);
    av_dict_set(&codec_options, "crf", std::to_string(crf).c_str(), 0);
  } else {
    // constant quantizer: crf 23 -> q 4 (2 best, 31 worst)
    enc->flags |= AV_CODEC_FLAG_QSCALE;
    enc->global_quality = FF_QP2LAMBDA * std::clamp(crf / 6, 2, 31);
  }
  rc = avcodec_open2(enc, codec, &codec_options);
  av_dict_free(&codec_options);
  if (rc < 0) return MakeError(std::string("video: cannot open ") + codec->name + ": " + AvError(rc));
  rc = avcodec_parameters_from_context(impl->stream->codecpar, enc);
  if (rc < 0) return MakeError("video: " + AvError(rc));
  impl->stream->time_base = enc->time_base;
  impl->stream->avg_frame_rate = rate;

  impl->frame->format = enc->pix_fmt;
  impl->frame->width = enc->width;
  impl->frame->height = enc->height;
  rc = av_frame_get_buffer(impl->frame, 0);
  if (rc < 0) return MakeError("video: " + AvError(rc));
  impl->sws = sws_getContext(options.width, options.height, AV_PIX_FMT_RGB24, options.width,
                             options.height, AV_PIX_FMT_YUV420P, SWS_BILINEAR, nullptr, nullptr,
                             nullptr);
  if (impl->sws == nullptr) return MakeError("video: no RGB to yuv420p converter");

  rc = avio_open(&impl->format->pb, impl->tmp_path.c_str(), AVIO_FLAG_WRITE);
  if (rc < 0) return MakeError("video: cannot write " + impl->tmp_path + ": " + AvError(rc));
  rc = avformat_write_header(impl->format, nullptr);
  if (rc < 0) return MakeError("video: cannot write the header: " + AvError(rc));
  impl->header_written = true;
  if (options.threaded) {
    impl->threaded = true;
    Impl* raw = impl.get();
    impl->worker = std::thread([raw] { raw->WorkerLoop(); });
  }
  return std::unique_ptr<VideoWriter>(new VideoWriter(std::move(impl)));
}

Status VideoWriter::AddFrame(const uint8_t* rgb, bool bottom_up) {
  Impl& p = *impl_;
  if (p.closed) return MakeError("video: AddFrame after Close");
  if (rgb == nullptr) return MakeError("video: null frame");
  if (!p.threaded) {
    ++p.frames;
    return p.ConvertAndEncode(rgb, bottom_up);
  }
  size_t bytes = static_cast<size_t>(p.width) * p.height * 3;
  std::unique_lock<std::mutex> lock(p.mutex);
  p.changed.wait(lock, [&p] { return p.queue.size() < Impl::kMaxQueued || !p.worker_status.ok(); });
  if (!p.worker_status.ok()) return p.worker_status;
  std::vector<uint8_t> buffer;
  if (!p.spare.empty()) {
    buffer = std::move(p.spare.back());
    p.spare.pop_back();
  }
  buffer.resize(bytes);
  std::memcpy(buffer.data(), rgb, bytes);
  p.queue.push_back(Impl::Pending{std::move(buffer), bottom_up});
  ++p.frames;
  lock.unlock();
  p.changed.notify_all();
  return Status::Ok();
}

Status VideoWriter::Close() {
  Impl& p = *impl_;
  if (p.closed) return Status::Ok();
  p.closed = true;
  p.StopWorker();
  Status flushed = p.worker_status.ok() ? p.Encode(nullptr) : p.worker_status;
  int rc = av_write_trailer(p.format);
  avio_closep(&p.format->pb);
  if (!flushed.ok()) {
    std::remove(p.tmp_path.c_str());
    return flushed;
  }
  if (rc < 0) {
    std::remove(p.tmp_path.c_str());
    return MakeError("video: cannot finish " + p.path + ": " + AvError(rc));
  }
  if (std::rename(p.tmp_path.c_str(), p.path.c_str()) != 0) {
    std::remove(p.tmp_path.c_str());
    return MakeError("video: cannot rename into " + p.path);
  }
  return Status::Ok();
}

Result<VideoInfo> ProbeVideo(const std::string& path) {
  QuietFfmpeg();
  AVFormatContext* format = nullptr;
  int rc = avformat_open_input(&format, path.c_str(), nullptr, nullptr);
  if (rc < 0) return MakeError("cannot open video " + path + ": " + AvError(rc));
  VideoInfo info;
  std::string error;
  rc = avformat_find_stream_info(format, nullptr);
  int index = rc < 0 ? rc : av_find_best_stream(format, AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
  if (index < 0) {
    error = path + ": no video stream";
  } else {
    AVStream* stream = format->streams[index];
    info.codec = avcodec_get_name(stream->codecpar->codec_id);
    const char* pix = av_get_pix_fmt_name(static_cast<AVPixelFormat>(stream->codecpar->format));
    info.pix_fmt = pix ? pix : "";
    info.width = stream->codecpar->width;
    info.height = stream->codecpar->height;
    info.fps = av_q2d(stream->avg_frame_rate);
    if (stream->duration != AV_NOPTS_VALUE) {
      info.duration_s = stream->duration * av_q2d(stream->time_base);
    } else if (format->duration != AV_NOPTS_VALUE) {
      info.duration_s = static_cast<double>(format->duration) / AV_TIME_BASE;
    }
    AVPacket* packet = av_packet_alloc();
    while (packet != nullptr && av_read_frame(format, packet) >= 0) {
      if (packet->stream_index == index) ++info.frames;
      av_packet_unref(packet);
    }
    av_packet_free(&packet);
  }
  avformat_close_input(&format);
  if (!error.empty()) return MakeError(error);
  return info;
}

Result<Image> ReadVideoFrame(const std::string& path, int index) {
  QuietFfmpeg();
  AVFormatContext* format = nullptr;
  int rc = avformat_open_input(&format, path.c_str(), nullptr, nullptr);
  if (rc < 0) return MakeError("cannot open video " + path + ": " + AvError(rc));
  AVCodecContext* decoder = nullptr;
  AVPacket* packet = av_packet_alloc();
  AVFrame* frame = av_frame_alloc();
  Image image;
  std::string error;
  int stream = -1;
  const AVCodec* codec = nullptr;
  if (avformat_find_stream_info(format, nullptr) < 0 ||
      (stream = av_find_best_stream(format, AVMEDIA_TYPE_VIDEO, -1, -1, &codec, 0)) < 0 ||
      codec == nullptr) {
    error = path + ": no decodable video stream";
  } else {
    decoder = avcodec_alloc_context3(codec);
    avcodec_parameters_to_context(decoder, format->streams[stream]->codecpar);
    if (avcodec_open2(decoder, codec, nullptr) < 0) error = path + ": cannot open the decoder";
  }
  int seen = 0;
  bool done = false, draining = false;
  while (error.empty() && !done) {
    if (!draining) {
      rc = av_read_frame(format, packet);
      if (rc < 0) {
        draining = true;
        avcodec_send_packet(decoder, nullptr);
      } else {
        if (packet->stream_index == stream) avcodec_send_packet(decoder, packet);
        av_packet_unref(packet);
      }
    }
    while (!done && avcodec_receive_frame(decoder, frame) == 0) {
      if (seen++ < index) continue;
      image.width = frame->width;
      image.height = frame->height;
      image.rgb.resize(static_cast<size_t>(frame->width) * frame->height * 3);
      SwsContext* sws = sws_getContext(frame->width, frame->height,
                                       static_cast<AVPixelFormat>(frame->format), frame->width,
                                       frame->height, AV_PIX_FMT_RGB24, SWS_BILINEAR, nullptr,
                                       nullptr, nullptr);
      uint8_t* dst[1] = {image.rgb.data()};
      int dst_stride[1] = {frame->width * 3};
      if (sws == nullptr) {
        error = "no converter to RGB";
      } else {
        sws_scale(sws, frame->data, frame->linesize, 0, frame->height, dst, dst_stride);
        sws_freeContext(sws);
      }
      done = true;
    }
    if (draining && !done) {
      if (error.empty()) error = path + ": has only " + std::to_string(seen) + " frames";
      break;
    }
  }
  av_frame_free(&frame);
  av_packet_free(&packet);
  avcodec_free_context(&decoder);
  avformat_close_input(&format);
  if (!error.empty()) return MakeError(error);
  return image;
}

}  // namespace aro
