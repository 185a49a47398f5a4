#include "envs/render/image_io.h"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace mimicpool {

// libpng's simplified API (1.6): a whole image in one call, errors as a message instead of longjmp.
void WritePng(const std::string& path, const Image& image) {
  if (image.width <= 0 || image.height <= 0 || image.rgb.size() != static_cast<size_t>(image.width) * image.height * 3)
    throw Error(path + ": cannot write an empty or mis-sized image (" + std::to_string(image.width) + "x" +
                std::to_string(image.height) + ")");
  WriteAtomically(path, [&](const std::string& tmp) {
    png_image png;
    std::memset(&png, 0, sizeof png);
    png.version = PNG_IMAGE_VERSION;
    png.width = static_cast<png_uint_32>(image.width);
    png.height = static_cast<png_uint_32>(image.height);
    png.format = PNG_FORMAT_RGB;
    const int ok = png_image_write_to_file(&png, tmp.c_str(), 0, image.rgb.data(), image.width * 3, nullptr);
    const std::string message = png.message;
    png_image_free(&png);
    if (!ok) throw Error(path + ": cannot write PNG (" + message + ")");
  });
}

Image ReadPng(const std::string& path) {
  png_image png;
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&png, path.c_str())) {
    const std::string message = png.message;
    png_image_free(&png);
    throw Error(path + ": cannot read PNG (" + message + ")");
  }
  png.format = PNG_FORMAT_RGB;
  Image image(static_cast<int>(png.width), static_cast<int>(png.height));
  if (!png_image_finish_read(&png, nullptr, image.rgb.data(), image.width * 3, nullptr)) {
    const std::string message = png.message;
    png_image_free(&png);
    throw Error(path + ": cannot read PNG (" + message + ")");
  }
  return image;
}

int SheetColumns(int count, int columns) {
  if (columns > 0) return std::min(columns, std::max(1, count));
  if (count <= 4) return std::max(1, count);
  return static_cast<int>(std::ceil(std::sqrt(static_cast<double>(count))));
}

Image ContactSheet(const std::vector<Image>& frames, int columns) {
  if (frames.empty()) throw Error("contact sheet: no frames");
  const int w = frames[0].width, h = frames[0].height, n = static_cast<int>(frames.size());
  const int cols = SheetColumns(n, columns), rows = (n + cols - 1) / cols;
  Image sheet(cols * w, rows * h, 40);
  for (int i = 0; i < n; ++i) {
    const Image& f = frames[i];
    if (f.width != w || f.height != h)
      throw Error("contact sheet: frame " + std::to_string(i) + " is " + std::to_string(f.width) + "x" +
                  std::to_string(f.height) + ", the first is " + std::to_string(w) + "x" + std::to_string(h));
    const int x0 = (i % cols) * w, y0 = (i / cols) * h;
    for (int y = 0; y < h; ++y) std::memcpy(sheet.pixel(x0, y0 + y), f.pixel(0, y), static_cast<size_t>(w) * 3);
  }
  return sheet;
}

}  // namespace mimicpool
