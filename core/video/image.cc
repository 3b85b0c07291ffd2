#include "core/video/image.h"

#include <png.h>

#include <algorithm>
#include <cstring>

#include "core/common/fs.h"

namespace aro {
namespace {

void PngWriteToString(png_structp png, png_bytep data, png_size_t length) {
  auto* out = static_cast<std::string*>(png_get_io_ptr(png));
  out->append(reinterpret_cast<const char*>(data), length);
}
void PngFlush(png_structp) {}

struct ReadCursor {
  const std::string* bytes;
  size_t offset;
};
void PngReadFromString(png_structp png, png_bytep data, png_size_t length) {
  auto* cursor = static_cast<ReadCursor*>(png_get_io_ptr(png));
  if (cursor->offset + length > cursor->bytes->size()) {
    png_error(png, "truncated PNG data");
  }
  std::memcpy(data, cursor->bytes->data() + cursor->offset, length);
  cursor->offset += length;
}

// libpng reports errors by longjmp; these keep the message for the Result
void PngError(png_structp png, png_const_charp message) {
  auto* text = static_cast<std::string*>(png_get_error_ptr(png));
  if (text != nullptr) *text = message;
  png_longjmp(png, 1);
}
void PngWarning(png_structp, png_const_charp) {}

}  // namespace

Image MakeImage(const uint8_t* rgb, int width, int height, bool bottom_up) {
  Image image;
  image.width = width;
  image.height = height;
  size_t row = static_cast<size_t>(width) * 3;
  image.rgb.resize(row * height);
  for (int y = 0; y < height; ++y) {
    int src = bottom_up ? height - 1 - y : y;
    std::memcpy(image.rgb.data() + row * y, rgb + row * src, row);
  }
  return image;
}

Image ResizeImage(const Image& image, int width, int height) {
  Image out;
  if (image.empty() || width <= 0 || height <= 0) return out;
  out.width = width;
  out.height = height;
  out.rgb.resize(static_cast<size_t>(width) * height * 3);
  for (int y = 0; y < height; ++y) {
    int y0 = static_cast<int>(static_cast<int64_t>(y) * image.height / height);
    int y1 = std::max(y0 + 1, static_cast<int>(static_cast<int64_t>(y + 1) * image.height / height));
    for (int x = 0; x < width; ++x) {
      int x0 = static_cast<int>(static_cast<int64_t>(x) * image.width / width);
      int x1 = std::max(x0 + 1, static_cast<int>(static_cast<int64_t>(x + 1) * image.width / width));
      // average the source box that maps onto this pixel
      uint32_t sum[3] = {0, 0, 0};
      for (int sy = y0; sy < y1; ++sy) {
        const uint8_t* p = image.rgb.data() + (static_cast<size_t>(sy) * image.width + x0) * 3;
        for (int sx = x0; sx < x1; ++sx, p += 3) {
          sum[0] += p[0];
          sum[1] += p[1];
          sum[2] += p[2];
        }
      }
      uint32_t n = static_cast<uint32_t>((y1 - y0) * (x1 - x0));
      uint8_t* q = out.rgb.data() + (static_cast<size_t>(y) * width + x) * 3;
      for (int c = 0; c < 3; ++c) q[c] = static_cast<uint8_t>((sum[c] + n / 2) / n);
    }
  }
  return out;
}

Result<Image> ConcatHorizontal(const std::vector<Image>& images) {
  if (images.empty()) return MakeError("no images to concatenate");
  Image out;
  out.height = images[0].height;
  for (const auto& image : images) {
    if (image.height != out.height) return MakeError("images differ in height");
    out.width += image.width;
  }
  size_t row = static_cast<size_t>(out.width) * 3;
  out.rgb.resize(row * out.height);
  size_t x_offset = 0;
  for (const auto& image : images) {
    size_t image_row = static_cast<size_t>(image.width) * 3;
    for (int y = 0; y < out.height; ++y) {
      std::memcpy(out.rgb.data() + row * y + x_offset, image.rgb.data() + image_row * y,
                  image_row);
    }
    x_offset += image_row;
  }
  return out;
}

Result<std::string> EncodePng(const Image& image) {
  if (image.empty() || image.rgb.size() != static_cast<size_t>(image.width) * image.height * 3) {
    return MakeError("PNG: empty or inconsistent image");
  }
  std::string error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, PngError, PngWarning);
  if (png == nullptr) return MakeError("PNG: out of memory");
  png_infop info = png_create_info_struct(png);
  std::string out;
  std::vector<png_bytep> rows(image.height);
  if (info == nullptr || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return MakeError("PNG encode failed: " + error);
  }
  png_set_write_fn(png, &out, PngWriteToString, PngFlush);
  png_set_IHDR(png, info, image.width, image.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 6);
  for (int y = 0; y < image.height; ++y) {
    rows[y] = const_cast<png_bytep>(image.rgb.data() + static_cast<size_t>(y) * image.width * 3);
  }
  png_set_rows(png, info, rows.data());
  png_write_png(png, info, PNG_TRANSFORM_IDENTITY, nullptr);
  png_destroy_write_struct(&png, &info);
  return out;
}

Result<Image> DecodePng(const std::string& bytes) {
  if (bytes.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8)) {
    return MakeError("not a PNG file");
  }
  std::string error;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, PngError, PngWarning);
  if (png == nullptr) return MakeError("PNG: out of memory");
  png_infop info = png_create_info_struct(png);
  Image image;
  std::vector<png_bytep> rows;
  ReadCursor cursor{&bytes, 0};
  if (info == nullptr || setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return MakeError("PNG decode failed: " + error);
  }
  png_set_read_fn(png, &cursor, PngReadFromString);
  png_read_info(png, info);
  // any PNG becomes 8-bit RGB
  png_set_strip_16(png);
  png_set_strip_alpha(png);
  png_set_packing(png);
  png_byte color = png_get_color_type(png, info);
  if (color == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color == PNG_COLOR_TYPE_GRAY || color == PNG_COLOR_TYPE_GRAY_ALPHA) {
    png_set_expand_gray_1_2_4_to_8(png);
    png_set_gray_to_rgb(png);
  }
  png_read_update_info(png, info);
  image.width = static_cast<int>(png_get_image_width(png, info));
  image.height = static_cast<int>(png_get_image_height(png, info));
  if (png_get_rowbytes(png, info) != static_cast<size_t>(image.width) * 3) {
    png_error(png, "unsupported pixel layout");
  }
  image.rgb.resize(static_cast<size_t>(image.width) * image.height * 3);
  rows.resize(image.height);
  for (int y = 0; y < image.height; ++y) {
    rows[y] = image.rgb.data() + static_cast<size_t>(y) * image.width * 3;
  }
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return image;
}

Status WritePng(const std::string& path, const Image& image) {
  auto bytes = EncodePng(image);
  if (!bytes.ok()) return MakeError(bytes.error());
  return WriteFileAtomic(path, *bytes);
}

Result<Image> ReadPng(const std::string& path) {
  auto bytes = ReadFile(path);
  if (!bytes.ok()) return MakeError(bytes.error());
  auto image = DecodePng(*bytes);
  if (!image.ok()) return MakeError(path + ": " + image.error());
  return image;
}

}  // namespace aro
