#include "tools/sdfslice/sdfslice.hpp"

#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "formats/png_image.hpp"
#include "formats/vdb_file.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/numbers.hpp"
#include "libcommon/io.hpp"
#include "libcommon/log.hpp"

namespace lm {

void zone_colour(int id, unsigned char rgb[3]) {
  // Well separated, colour-blind-safe hues (Okabe-Ito), then repeats.
  static const unsigned char palette[][3] = {{0, 0, 0},       {230, 159, 0},  {0, 158, 115},
                                             {204, 121, 167}, {86, 180, 233}, {213, 94, 0},
                                             {240, 228, 66},  {0, 114, 178}};
  const auto& c = palette[static_cast<unsigned>(std::max(id, 0)) % 8];
  rgb[0] = c[0], rgb[1] = c[1], rgb[2] = c[2];
}

void declare_sdfslice_options(Tool& tool, SdfSliceOptions& o) {
  tool.option("input", o.input, "Input .vdb ('-' is stdin)", "path");
  tool.option("-o,--output", o.output, "Output PNG ('-' is stdout)", "path");
  tool.choice("--axis", o.axis, {"x", "y", "z"}, "Normal of the cut plane");
  tool.option("--at", o.at, "Position of the plane along the axis (nan: the middle of the field)",
              "world units");
  tool.option("--width", o.width, "Image width; the height follows the field's aspect ratio", "pixels");
  tool.option("--window", o.window,
              "Part of the plane to show, U0,V0,U1,V1 along the image's axes (z cut: x,y; x cut: y,z; "
              "y cut: x,z); empty: the whole band", "world units");
}

namespace {
// Diverging map over φ in [-band, band]: deep blue inside, white at the surface,
// deep red outside; beyond the band (inactive voxels) a pale version of the side.
void phi_colour(float phi, float band, bool in_band, unsigned char rgb[3]) {
  const float s = std::clamp(phi / band, -1.0f, 1.0f);
  const float a = std::abs(s);
  unsigned char r, g, b;
  if (s < 0) {
    r = static_cast<unsigned char>(255 * (1 - 0.85f * a));
    g = static_cast<unsigned char>(255 * (1 - 0.6f * a));
    b = 255;
  } else {
    r = 255;
    g = static_cast<unsigned char>(255 * (1 - 0.75f * a));
    b = static_cast<unsigned char>(255 * (1 - 0.8f * a));
  }
  if (!in_band) {  // pale: the field is only a sign there
    r = static_cast<unsigned char>(r / 2 + 110), g = static_cast<unsigned char>(g / 2 + 110),
    b = static_cast<unsigned char>(b / 2 + 110);
  }
  rgb[0] = r, rgb[1] = g, rgb[2] = b;
}
}  // namespace

int run_sdfslice(const SdfSliceOptions& o, RunContext& ctx) {
  if (o.width < 16 || o.width > 16384) throw UsageError("--width must be within 16..16384 pixels");
  AtomicOutput out(o.output, true);
  const SdfFile file = read_sdf(o.input);
  // The image's axes are the other two in order (y cut: x across, z up).
  const int axis = o.axis[0] - 'x', u = axis == 0 ? 1 : 0, v = axis == 2 ? 1 : 2;
  const double dx = file.voxel_size();
  const float band = file.surface->background();

  const openvdb::CoordBBox box = file.surface->evalActiveVoxelBoundingBox();
  if (box.empty()) throw BadInputError(display_name(o.input) + ": the field has no band voxels");
  // Frame: the band's box in the two in-plane axes, one voxel of margin.
  double u0 = (box.min()[u] - 1) * dx, u1 = (box.max()[u] + 1) * dx;
  double v0 = (box.min()[v] - 1) * dx, v1 = (box.max()[v] + 1) * dx;
  if (!o.window.empty()) {
    const std::vector<double> w = parse_number_list(o.window, "--window");
    if (w.size() != 4 || !(w[0] < w[2]) || !(w[1] < w[3]))
      throw UsageError("--window needs U0,V0,U1,V1 with U0 < U1 and V0 < V1 (world units)");
    u0 = w[0], v0 = w[1], u1 = w[2], v1 = w[3];
  }
  const double at = !std::isnan(o.at) ? o.at : 0.5 * (box.min()[axis] + box.max()[axis]) * dx;
  const int width = o.width;
  const int height = std::max(16, static_cast<int>(std::lround(width * (v1 - v0) / (u1 - u0))));
  const double px = (u1 - u0) / width;

  // φ and zone per pixel, sampled at the pixel centre (trilinear for φ, nearest for zones).
  std::vector<float> phi(static_cast<std::size_t>(width) * height);
  std::vector<int> zone(phi.size(), -1);
  std::vector<unsigned char> active(phi.size(), 0);
  {
    openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> sampler(*file.surface);
    auto zacc = file.zone->getConstAccessor();
    auto facc = file.surface->getConstAccessor();
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        openvdb::Vec3d w;
        w[axis] = at;
        w[u] = u0 + (x + 0.5) * px;
        w[v] = v1 - (y + 0.5) * px;  // image rows run top-down
        const std::size_t i = static_cast<std::size_t>(y) * width + x;
        phi[i] = sampler.wsSample(w);
        const openvdb::Coord c = file.surface->transform().worldToIndexNodeCentered(w);
        active[i] = facc.isValueOn(c);
        zone[i] = zacc.getValue(c);
      }
    }
  }

  RgbImage image(width, height);
  std::size_t contour_pixels = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      unsigned char rgb[3];
      phi_colour(phi[i], band, active[i], rgb);
      // Zero contour: a sign change to the right or below (drawn two pixels thick
      // for legibility), in the colour of the zone that owns the surface there.
      bool on_contour = false;
      for (int dy = -1; dy <= 1 && !on_contour; ++dy)
        for (int dxp = -1; dxp <= 1 && !on_contour; ++dxp) {
          const int xx = x + dxp, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= width || yy >= height) continue;
          const std::size_t j = static_cast<std::size_t>(yy) * width + xx;
          on_contour = (phi[i] < 0) != (phi[j] < 0) && active[i];
        }
      if (on_contour) {
        zone_colour(zone[i], rgb);
        ++contour_pixels;
      }
      image.set(x, y, rgb[0], rgb[1], rgb[2]);
    }
  }

  const std::string png = encode_png(image);
  out.stream().write(png.data(), static_cast<std::streamsize>(png.size()));
  out.commit();

  auto& r = ctx.report;
  r["input"] = {{"path", o.input}};
  r["axis"] = o.axis;
  r["at"] = at;
  r["width"] = width;
  r["height"] = height;
  r["contour_pixels"] = contour_pixels;
  r["zones"] = Report::array();
  for (const auto& z : file.zones.zones()) {
    unsigned char rgb[3];
    zone_colour(z.id, rgb);
    char hex[8];
    std::snprintf(hex, sizeof hex, "#%02x%02x%02x", rgb[0], rgb[1], rgb[2]);
    r["zones"].push_back({{"id", z.id}, {"name", z.name}, {"colour", hex}});
    log::debug("zone " + z.name + " is drawn in " + hex);
  }
  return 0;
}

}  // namespace lm
