// sdfslice.hpp — a PNG of a cut plane through a levelmesh distance field: φ as a
// colour map (blue inside, red outside, pale beyond the band), the zero contour
// drawn in the colour of the zone that owns it, as in the paper's Figure 11.
// Light header; the picture needs no display (VTK's image path, no OpenGL).
#pragma once

#include <limits>
#include <string>

#include "libcommon/tool.hpp"

namespace lm {

struct SdfSliceOptions {
  std::string input = "-";    // .vdb, "-" for stdin
  std::string output = "-";   // .png, "-" for stdout
  std::string axis = "z";     // normal of the cut plane: x, y or z
  // Plane position along the axis, world units; NaN (the default) is the middle
  // of the field's band.
  double at = std::numeric_limits<double>::quiet_NaN();
  int width = 1024;           // image width in pixels (height follows the aspect ratio)
  // "U0,V0,U1,V1": the part of the plane to show, world units along the image's
  // horizontal and vertical axes; empty: the band's extent.
  std::string window;
};

void declare_sdfslice_options(Tool& tool, SdfSliceOptions& options);
int run_sdfslice(const SdfSliceOptions& options, RunContext& ctx);

// RGB colour of zone ID (the same palette everywhere in levelmesh pictures).
void zone_colour(int id, unsigned char rgb[3]);

}  // namespace lm
