#include "formats/png_image.hpp"

#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGWriter.h>
#include <vtkUnsignedCharArray.h>

#include <algorithm>
#include <cstring>

#include "libcommon/errors.hpp"

namespace lm {

RgbImage::RgbImage(int w, int h, unsigned char r, unsigned char g, unsigned char b)
    : width(w), height(h) {
  if (w < 0 || h < 0)
    throw InternalError("RgbImage: negative size " + std::to_string(w) + "x" + std::to_string(h));
  rgb.resize(3 * static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  fill(r, g, b);
}

void RgbImage::fill(unsigned char r, unsigned char g, unsigned char b) {
  for (std::size_t i = 0; i + 2 < rgb.size(); i += 3) rgb[i] = r, rgb[i + 1] = g, rgb[i + 2] = b;
}

std::string encode_png(const RgbImage& image,
                       const std::vector<std::pair<std::string, std::string>>& text) {
  const std::size_t row_bytes = 3 * static_cast<std::size_t>(std::max(image.width, 0));
  if (image.width < 1 || image.height < 1 ||
      image.rgb.size() != row_bytes * static_cast<std::size_t>(image.height))
    throw InternalError("encode_png: an image of " + std::to_string(image.width) + "x" +
                        std::to_string(image.height) + " pixels holds " +
                        std::to_string(image.rgb.size()) + " bytes");

  vtkNew<vtkImageData> data;
  data->SetDimensions(image.width, image.height, 1);
  data->AllocateScalars(VTK_UNSIGNED_CHAR, 3);
  auto* pixels = static_cast<unsigned char*>(data->GetScalarPointer());
  // VTK images start at the bottom row; ours at the top.
  for (int y = 0; y < image.height; ++y)
    std::memcpy(pixels + static_cast<std::size_t>(image.height - 1 - y) * row_bytes,
                image.rgb.data() + static_cast<std::size_t>(y) * row_bytes, row_bytes);

  vtkNew<vtkPNGWriter> writer;
  writer->SetInputData(data);
  for (const auto& [key, value] : text) writer->AddText(key.c_str(), value.c_str());
  writer->WriteToMemoryOn();
  writer->Write();
  vtkUnsignedCharArray* png = writer->GetResult();
  if (!png || png->GetNumberOfValues() == 0) throw InternalError("the PNG encoder produced nothing");
  return std::string(reinterpret_cast<const char*>(png->GetPointer(0)),
                     static_cast<std::size_t>(png->GetNumberOfValues()));
}

}  // namespace lm
