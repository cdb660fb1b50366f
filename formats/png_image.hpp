// png_image.hpp — a tiny RGB raster for levelmesh pictures, and its PNG encoding.
//
// Tools that draw pictures (meshslice, sdfslice) paint into an RgbImage and
// hand it to encode_png(), which returns the bytes of a PNG file for an
// AtomicOutput. Light header: VTK (whose image path does the encoding, no
// display needed) stays inside png_image.cpp.
#pragma once

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace lm {

// WIDTH x HEIGHT pixels of 8-bit RGB. Invariant (checked by encode_png):
// rgb.size() == 3 * width * height. Pixels are stored row after row, row 0 at
// the top of the picture, each row left to right, 3 bytes (r, g, b) a pixel.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<unsigned char> rgb;  // 3 * width * height bytes, row 0 = top

  RgbImage() = default;
  // A WIDTH x HEIGHT image filled with (r, g, b), white by default. Throws
  // InternalError for a negative size (a bug in the caller).
  RgbImage(int width, int height, unsigned char r = 255, unsigned char g = 255,
           unsigned char b = 255);

  // Sets every pixel to (r, g, b).
  void fill(unsigned char r, unsigned char g, unsigned char b);

  // Sets pixel (x, y), x to the right and y down from the top-left corner.
  // Pixels outside the image are ignored, so drawing code may clip this way.
  void set(int x, int y, unsigned char r, unsigned char g, unsigned char b) {
    if (x < 0 || y < 0 || x >= width || y >= height) return;
    unsigned char* p = &rgb[3 * (static_cast<std::size_t>(y) * width + x)];
    p[0] = r, p[1] = g, p[2] = b;
  }

  // The 3 bytes of pixel (x, y), which must lie inside the image (unchecked).
  const unsigned char* pixel(int x, int y) const {
    return &rgb[3 * (static_cast<std::size_t>(y) * width + x)];
  }
};

// The bytes of a PNG file (8-bit RGB) showing IMAGE, the top row first as in
// any picture. TEXT: optional key/value pairs stored as PNG tEXt chunks (e.g.
// the provenance: the tool, its command line and its inputs' checksums).
// Throws InternalError when IMAGE breaks its invariant or has no pixels, and
// when the encoder produces nothing. Equal inputs give identical bytes.
std::string encode_png(const RgbImage& image,
                       const std::vector<std::pair<std::string, std::string>>& text = {});

}  // namespace lm
