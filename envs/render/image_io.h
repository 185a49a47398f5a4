// RGB images in memory, PNG files (libpng) and contact sheets (frames tiled into one image).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mimicpool {

// 8-bit RGB, rows top to bottom, 3 bytes per pixel.
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // width x height x 3

  Image() = default;
  Image(int w, int h, uint8_t fill = 0) : width(w), height(h), rgb(static_cast<size_t>(w) * h * 3, fill) {}
  uint8_t* pixel(int x, int y) { return rgb.data() + (static_cast<size_t>(y) * width + x) * 3; }
  const uint8_t* pixel(int x, int y) const { return rgb.data() + (static_cast<size_t>(y) * width + x) * 3; }
};

// Writes `image` as an 8-bit RGB PNG, atomically (a temporary beside `path`, then rename); errors name the path.
void WritePng(const std::string& path, const Image& image);
// Reads an 8-bit RGB or RGBA PNG (alpha dropped); errors name the path. For tests and tools.
Image ReadPng(const std::string& path);

// The frames tiled row by row into `columns` columns (0: a near-square grid, at most 4 frames in one row),
// each cell the size of the first frame; cells without a frame are left dark grey.
Image ContactSheet(const std::vector<Image>& frames, int columns = 0);
// The columns ContactSheet uses for `count` frames when asked for `columns`.
int SheetColumns(int count, int columns);

}  // namespace mimicpool
