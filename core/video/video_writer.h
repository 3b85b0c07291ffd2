// MP4 video export with libavcodec/libavformat/libswscale (linked PRIVATE,
// no FFmpeg header leaks out): H.264 (libx264) in yuv420p, MPEG-4 Part 2
// where libx264 is missing. The file is written under a temporary name and
// renamed on Close, so a killed job never leaves a half-written video.
//
// Threads: call a writer from one thread; it may encode on its own worker
// thread (VideoOptions::threaded). Separate writers are independent.
#ifndef ARO_CORE_VIDEO_VIDEO_WRITER_H_
#define ARO_CORE_VIDEO_VIDEO_WRITER_H_

#include <cstdint>
#include <memory>
#include <string>

#include "core/common/result.h"
#include "core/video/image.h"

namespace aro {

struct VideoOptions {
  int width = 640;   // even (yuv420p)
  int height = 480;  // even
  double fps = 30;   // any positive rate; 41.67 (125 Hz / 3) is stored as 125/3
  int crf = 23;      // x264 constant rate factor, 0..51; mapped to a qscale for mpeg4
  std::string preset = "veryfast";  // x264 speed preset
  std::string codec = "auto";       // auto: libx264 if present, else mpeg4
  // convert and encode on a worker thread, so that rendering the next frame
  // overlaps encoding this one
  bool threaded = true;
};

class VideoWriter {
 public:
  static Result<std::unique_ptr<VideoWriter>> Open(const std::string& path,
                                                   const VideoOptions& options);
  // Closes the file if Close was not called; errors are logged.
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  // `rgb`: width*height*3 bytes, copied before returning; bottom_up: rows in
  // GL order (bottom first), flipped while converting. A threaded writer
  // reports an encoding error at the next AddFrame or at Close.
  Status AddFrame(const uint8_t* rgb, bool bottom_up);
  // Flushes the encoder, writes the trailer, renames into place.
  Status Close();

  const std::string& codec_name() const;
  int64_t frames() const;

 private:
  struct Impl;
  explicit VideoWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// What libavformat reads back from a video file.
struct VideoInfo {
  std::string codec;      // e.g. "h264", "mpeg4"
  std::string pix_fmt;    // e.g. "yuv420p"
  int width = 0;
  int height = 0;
  int64_t frames = 0;     // counted video packets
  double duration_s = 0;  // of the video stream
  double fps = 0;         // average frame rate
};
Result<VideoInfo> ProbeVideo(const std::string& path);

// Decodes frame `index` (0 first) to RGB, top row first: thumbnails, tests.
Result<Image> ReadVideoFrame(const std::string& path, int index = 0);

// True when this libavcodec has the libx264 encoder.
bool HaveX264();

}  // namespace aro

#endif  // ARO_CORE_VIDEO_VIDEO_WRITER_H_
