#include "core/video/video_writer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "tests/support/test_support.h"

namespace aro {
namespace {

// top half white, bottom half black, in the given row order
std::vector<uint8_t> HalfWhite(int width, int height, bool bottom_up, int shift) {
  std::vector<uint8_t> rgb(static_cast<size_t>(width) * height * 3);
  for (int row = 0; row < height; ++row) {
    int y = bottom_up ? height - 1 - row : row;  // image row, top = 0
    for (int x = 0; x < width; ++x) {
      uint8_t v = y < height / 2 ? 255 : 0;
      if ((x + shift) % 16 < 2) v = 128;  // a moving stripe so frames differ
      uint8_t* p = &rgb[(static_cast<size_t>(row) * width + x) * 3];
      p[0] = p[1] = p[2] = v;
    }
  }
  return rgb;
}

class VideoWriterTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::MakeTempDir("aro_video"); }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  VideoInfo Write(const VideoOptions& options, int frames, bool bottom_up) {
    std::string path = dir_ + "/out.mp4";
    std::filesystem::remove(path);
    auto writer = VideoWriter::Open(path, options);
    EXPECT_TRUE(writer.ok()) << writer.error();
    if (!writer.ok()) return {};
    for (int f = 0; f < frames; ++f) {
      auto rgb = HalfWhite(options.width, options.height, bottom_up, f);
      EXPECT_TRUE((*writer)->AddFrame(rgb.data(), bottom_up).ok());
    }
    EXPECT_EQ((*writer)->frames(), frames);
    EXPECT_FALSE(std::filesystem::exists(path));  // only the temporary name so far
    Status closed = (*writer)->Close();
    EXPECT_TRUE(closed.ok()) << closed.error();
    auto info = ProbeVideo(path);
    EXPECT_TRUE(info.ok()) << info.error();
    return info.ok() ? *info : VideoInfo{};
  }
  std::string dir_;
};

TEST_F(VideoWriterTest, X264Mp4HasFrameCountDurationAndCodec) {
  ASSERT_TRUE(HaveX264()) << "Debian's libavcodec59 ships libx264; the encoder must be present";
  VideoOptions options;
  options.width = 64;
  options.height = 48;
  options.fps = 25;
  VideoInfo info = Write(options, 20, /*bottom_up=*/false);
  EXPECT_EQ(info.codec, "h264");
  EXPECT_EQ(info.pix_fmt, "yuv420p");
  EXPECT_EQ(info.width, 64);
  EXPECT_EQ(info.height, 48);
  EXPECT_EQ(info.frames, 20);
  EXPECT_NEAR(info.duration_s, 0.8, 0.041);
  EXPECT_NEAR(info.fps, 25, 0.01);
}

TEST_F(VideoWriterTest, NonIntegerRateFromControlRate) {
  VideoOptions options;
  options.width = 32;
  options.height = 32;
  options.fps = 125.0 / 3;  // hopper at 125 Hz, every third step
  options.threaded = false;
  VideoInfo info = Write(options, 25, false);
  EXPECT_EQ(info.frames, 25);
  EXPECT_NEAR(info.fps, 125.0 / 3, 0.01);
  EXPECT_NEAR(info.duration_s, 25 / (125.0 / 3), 0.025);
}

TEST_F(VideoWriterTest, Mpeg4Fallback) {
  VideoOptions options;
  options.width = 64;
  options.height = 48;
  options.fps = 30;
  options.codec = "mpeg4";
  VideoInfo info = Write(options, 12, false);
  EXPECT_EQ(info.codec, "mpeg4");
  EXPECT_EQ(info.frames, 12);
  EXPECT_NEAR(info.duration_s, 12 / 30.0, 0.034);
}

TEST_F(VideoWriterTest, BottomUpRowsAreFlipped) {
  VideoOptions options;
  options.width = 64;
  options.height = 64;
  options.fps = 10;
  options.crf = 10;
  for (bool bottom_up : {true, false}) {
    Write(options, 3, bottom_up);
    auto frame = ReadVideoFrame(dir_ + "/out.mp4", 0);
    ASSERT_TRUE(frame.ok()) << frame.error();
    ASSERT_EQ(frame->width, 64);
    // either row order gives the same picture: white on top
    int top = frame->rgb[(8 * 64 + 8) * 3];
    int bottom = frame->rgb[(56 * 64 + 8) * 3];
    EXPECT_GT(top, 200) << "bottom_up=" << bottom_up;
    EXPECT_LT(bottom, 50) << "bottom_up=" << bottom_up;
  }
}

TEST_F(VideoWriterTest, RejectsOddSizesAndBadRates) {
  VideoOptions odd;
  odd.width = 63;
  EXPECT_FALSE(VideoWriter::Open(dir_ + "/a.mp4", odd).ok());
  VideoOptions zero;
  zero.fps = 0;
  EXPECT_FALSE(VideoWriter::Open(dir_ + "/b.mp4", zero).ok());
  VideoOptions codec;
  codec.codec = "nonsense";
  EXPECT_FALSE(VideoWriter::Open(dir_ + "/c.mp4", codec).ok());
  EXPECT_FALSE(ProbeVideo(dir_ + "/missing.mp4").ok());
}

TEST_F(VideoWriterTest, AbandonedWriterLeavesNoTemporaryFile) {
  VideoOptions options;
  options.width = 32;
  options.height = 32;
  {
    auto writer = VideoWriter::Open(dir_ + "/x.mp4", options);
    ASSERT_TRUE(writer.ok());
    auto rgb = HalfWhite(32, 32, false, 0);
    ASSERT_TRUE((*writer)->AddFrame(rgb.data(), false).ok());
  }  // destructor closes
  EXPECT_TRUE(std::filesystem::exists(dir_ + "/x.mp4"));
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) files += entry.is_regular_file();
  EXPECT_EQ(files, 1);
}

}  // namespace
}  // namespace aro
