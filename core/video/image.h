// RGB images and PNG files (libpng): keyframe strips for PE prompts and GUI
// thumbnails. Any thread.
#ifndef ARO_CORE_VIDEO_IMAGE_H_
#define ARO_CORE_VIDEO_IMAGE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/common/result.h"

namespace aro {

// 8-bit RGB, top row first, rows packed (width*3 bytes)
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;

  bool empty() const { return width == 0 || height == 0; }
};

// `rgb` of width*height*3 bytes; bottom_up: rows in GL order (bottom first)
Image MakeImage(const uint8_t* rgb, int width, int height, bool bottom_up);

// Area-averaged downscale (or nearest-pixel upscale) to width x height.
Image ResizeImage(const Image& image, int width, int height);

// Images side by side, left to right; all must have the same height.
Result<Image> ConcatHorizontal(const std::vector<Image>& images);

// PNG bytes in memory (providers that accept images take them base64-encoded).
Result<std::string> EncodePng(const Image& image);
Result<Image> DecodePng(const std::string& bytes);

// Atomic write (temporary file, then rename), and read back.
Status WritePng(const std::string& path, const Image& image);
Result<Image> ReadPng(const std::string& path);

}  // namespace aro

#endif  // ARO_CORE_VIDEO_IMAGE_H_
