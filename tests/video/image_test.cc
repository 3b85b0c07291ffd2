#include "core/video/image.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "tests/support/test_support.h"

namespace aro {
namespace {

Image Gradient(int width, int height) {
  Image image;
  image.width = width;
  image.height = height;
  image.rgb.resize(static_cast<size_t>(width) * height * 3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      uint8_t* p = &image.rgb[(static_cast<size_t>(y) * width + x) * 3];
      p[0] = static_cast<uint8_t>(x * 7);
      p[1] = static_cast<uint8_t>(y * 11);
      p[2] = static_cast<uint8_t>(x + y);
    }
  return image;
}

TEST(ImageTest, PngRoundTripIsExact) {
  Image image = Gradient(37, 21);
  auto bytes = EncodePng(image);
  ASSERT_TRUE(bytes.ok()) << bytes.error();
  EXPECT_EQ(bytes->substr(1, 3), "PNG");
  auto back = DecodePng(*bytes);
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(back->width, 37);
  EXPECT_EQ(back->height, 21);
  EXPECT_EQ(back->rgb, image.rgb);
}

TEST(ImageTest, WritePngReadsBackFromDisk) {
  std::string dir = testing::MakeTempDir();
  std::string path = dir + "/strip.png";
  Image image = Gradient(16, 8);
  ASSERT_TRUE(WritePng(path, image).ok());
  auto back = ReadPng(path);
  ASSERT_TRUE(back.ok()) << back.error();
  EXPECT_EQ(back->rgb, image.rgb);
  // no temporary file is left beside it
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) files += entry.is_regular_file();
  EXPECT_EQ(files, 1);
  std::filesystem::remove_all(dir);
}

TEST(ImageTest, DecodeRejectsGarbage) {
  EXPECT_FALSE(DecodePng("not a png at all").ok());
  auto bytes = EncodePng(Gradient(8, 8));
  ASSERT_TRUE(bytes.ok());
  auto truncated = DecodePng(bytes->substr(0, bytes->size() / 2));
  EXPECT_FALSE(truncated.ok());
  EXPECT_FALSE(EncodePng(Image{}).ok());
}

TEST(ImageTest, MakeImageFlipsBottomUpRows) {
  // two rows: bottom (first in memory) red, top blue
  std::vector<uint8_t> gl = {255, 0, 0, 255, 0, 0, 0, 0, 255, 0, 0, 255};
  Image image = MakeImage(gl.data(), 2, 2, /*bottom_up=*/true);
  EXPECT_EQ(image.rgb[2], 255);  // top-left is blue
  EXPECT_EQ(image.rgb[0], 0);
  EXPECT_EQ(image.rgb[6], 255);  // bottom-left is red
  Image same = MakeImage(gl.data(), 2, 2, /*bottom_up=*/false);
  EXPECT_EQ(same.rgb, gl);
}

TEST(ImageTest, ResizeAveragesBoxes) {
  Image image;
  image.width = 4;
  image.height = 2;
  // left half 0, right half 200
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 4; ++x)
      for (int c = 0; c < 3; ++c) image.rgb.push_back(x < 2 ? 0 : 200);
  Image small = ResizeImage(image, 2, 1);
  ASSERT_EQ(small.width, 2);
  ASSERT_EQ(small.height, 1);
  EXPECT_EQ(small.rgb[0], 0);
  EXPECT_EQ(small.rgb[3], 200);
  Image one = ResizeImage(image, 1, 1);
  EXPECT_EQ(one.rgb[0], 100);
}

TEST(ImageTest, ConcatHorizontalPlacesImagesSideBySide) {
  Image a = Gradient(3, 2), b = Gradient(5, 2);
  auto strip = ConcatHorizontal({a, b});
  ASSERT_TRUE(strip.ok());
  EXPECT_EQ(strip->width, 8);
  EXPECT_EQ(strip->height, 2);
  // second row, fourth pixel = b's first pixel of its second row
  EXPECT_EQ(strip->rgb[(1 * 8 + 3) * 3 + 1], b.rgb[(1 * 5 + 0) * 3 + 1]);
  EXPECT_FALSE(ConcatHorizontal({a, Gradient(3, 3)}).ok());
  EXPECT_FALSE(ConcatHorizontal({}).ok());
}

}  // namespace
}  // namespace aro
