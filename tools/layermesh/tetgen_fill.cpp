// tetgen_fill.cpp — tetrahedralise_closed_surface(): the one file that
// includes tetgen.h, whose REAL macro breaks other headers (DEPENDENCIES.md
// quirk 5), so it stays out of unity batches. TetGen runs in a forked child
// that sends its answer back through a pipe: an input it cannot take may
// crash it while it unwinds its error (quirk 13), which must not take the
// tool down with it.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <map>
#include <string>

#include "tools/layermesh/cavity_fill.hpp"

#include <tetgen.h>  // last: its REAL macro

namespace lm {
namespace {

using Vec = std::array<double, 3>;

bool write_all(int fd, const void* data, std::size_t bytes) {
  const char* p = static_cast<const char*>(data);
  while (bytes > 0) {
    const ssize_t n = ::write(fd, p, bytes);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n, bytes -= std::size_t(n);
  }
  return true;
}

// The child: TetGen on the surface, its points and tetrahedra to FD as
// [points count, tets count] (two uint64), the points (3 doubles each), the
// tetrahedra (4 int32 each). Never returns.
[[noreturn]] void run_tetgen_child(int fd, const std::vector<Vec>& points,
                                   const std::vector<std::array<std::uint32_t, 3>>& triangles, double radius_edge,
                                   unsigned time_limit) {
  ::alarm(time_limit);  // a TetGen that loops is killed, and read as a failure
  // Its failed assertions would print to the tool's stderr: the parent
  // counts the failure, and the report says how many cavities stayed empty.
  const int null_fd = ::open("/dev/null", O_WRONLY);
  if (null_fd >= 0) ::dup2(null_fd, 2), ::dup2(null_fd, 1), ::close(null_fd);
  int code = 1;
  try {
    tetgenio in, out;
    in.firstnumber = 0;
    in.numberofpoints = int(points.size());
    in.pointlist = new REAL[points.size() * 3];
    for (std::size_t i = 0; i < points.size(); ++i)
      for (int k = 0; k < 3; ++k) in.pointlist[3 * i + std::size_t(k)] = points[i][std::size_t(k)];
    in.numberoffacets = int(triangles.size());
    in.facetlist = new tetgenio::facet[triangles.size()];
    for (std::size_t t = 0; t < triangles.size(); ++t) {
      tetgenio::facet& f = in.facetlist[t];
      tetgenio::init(&f);
      f.numberofpolygons = 1;
      f.polygonlist = new tetgenio::polygon[1];
      tetgenio::init(&f.polygonlist[0]);
      f.polygonlist[0].numberofvertices = 3;
      f.polygonlist[0].vertexlist = new int[3];
      for (int k = 0; k < 3; ++k) f.polygonlist[0].vertexlist[k] = int(triangles[t][std::size_t(k)]);
    }
    // p: a piecewise linear complex; Y: no point on it; q: quality inside;
    // Q: quiet; z: numbered from 0.
    std::string switches = "pYzQq" + std::to_string(radius_edge);
    std::vector<char> text(switches.begin(), switches.end());
    text.push_back('\0');
    tetrahedralize(text.data(), &in, &out);
    const std::uint64_t counts[2] = {std::uint64_t(out.numberofpoints), std::uint64_t(out.numberoftetrahedra)};
    if (out.numberofcorners == 4 && write_all(fd, counts, sizeof counts) &&
        write_all(fd, out.pointlist, sizeof(REAL) * 3 * std::size_t(out.numberofpoints)) &&
        write_all(fd, out.tetrahedronlist, sizeof(int) * 4 * std::size_t(out.numberoftetrahedra)))
      code = 0;
  } catch (...) {
    code = 1;
  }
  ::close(fd);
  ::_exit(code);
}

std::string read_all(int fd) {
  std::string bytes;
  char buffer[65536];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    bytes.append(buffer, std::size_t(n));
  }
  return bytes;
}

std::array<std::uint32_t, 3> sorted(std::array<std::uint32_t, 3> t) {
  std::sort(t.begin(), t.end());
  return t;
}

}  // namespace

std::optional<Tetrahedra> tetrahedralise_closed_surface(const std::vector<Vec>& points,
                                                        const std::vector<std::array<std::uint32_t, 3>>& triangles,
                                                        double radius_edge, unsigned time_limit) {
  if (points.size() < 4 || triangles.size() < 4) return std::nullopt;
  int pipe_ends[2];
  if (::pipe(pipe_ends) != 0) return std::nullopt;
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(pipe_ends[0]), ::close(pipe_ends[1]);
    return std::nullopt;
  }
  if (child == 0) {
    ::close(pipe_ends[0]);
    run_tetgen_child(pipe_ends[1], points, triangles, radius_edge, time_limit);
  }
  ::close(pipe_ends[1]);
  const std::string bytes = read_all(pipe_ends[0]);  // read while it writes: a pipe holds 64 KiB
  ::close(pipe_ends[0]);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return std::nullopt;

  // The answer, checked: sizes, the surface's points unchanged and first,
  // indices in range, and the tetrahedra closing on the triangles.
  std::uint64_t counts[2];
  if (bytes.size() < sizeof counts) return std::nullopt;
  std::memcpy(counts, bytes.data(), sizeof counts);
  const std::uint64_t np = counts[0], nt = counts[1];
  if (np < points.size() || np > (std::uint64_t(1) << 31) || nt == 0 || nt > (std::uint64_t(1) << 31) ||
      bytes.size() != sizeof counts + np * 3 * sizeof(double) + nt * 4 * sizeof(int))
    return std::nullopt;
  Tetrahedra result;
  result.points.resize(np);
  std::memcpy(result.points.data(), bytes.data() + sizeof counts, np * 3 * sizeof(double));
  for (std::size_t i = 0; i < points.size(); ++i)
    if (result.points[i] != points[i]) return std::nullopt;
  std::vector<int> corners(nt * 4);
  std::memcpy(corners.data(), bytes.data() + sizeof counts + np * 3 * sizeof(double), nt * 4 * sizeof(int));
  result.tets.resize(nt);
  double volume = 0;
  for (std::size_t t = 0; t < nt; ++t) {
    for (int k = 0; k < 4; ++k) {
      const int v = corners[4 * t + std::size_t(k)];
      if (v < 0 || std::uint64_t(v) >= np) return std::nullopt;
      result.tets[t][std::size_t(k)] = std::uint32_t(v);
    }
    std::array<std::uint32_t, 4>& q = result.tets[t];
    double v = tetrahedron_volume(result.points[q[0]], result.points[q[1]], result.points[q[2]], result.points[q[3]]);
    if (v < 0) std::swap(q[0], q[1]), v = -v;
    if (!(v > 0)) return std::nullopt;
    volume += v;
  }
  // Every face of a tetrahedron: once on the surface (a triangle given) or
  // twice inside; every triangle given, once.
  std::map<std::array<std::uint32_t, 3>, int> uses;
  for (const auto& q : result.tets)
    for (int skip = 0; skip < 4; ++skip) {
      std::array<std::uint32_t, 3> face{};
      for (int k = 0, j = 0; k < 4; ++k)
        if (k != skip) face[std::size_t(j++)] = q[std::size_t(k)];
      ++uses[sorted(face)];
    }
  for (const auto& t : triangles) {
    const auto it = uses.find(sorted(t));
    if (it == uses.end() || it->second != 1) return std::nullopt;
    it->second = -1;  // seen as a triangle
  }
  for (const auto& [face, n] : uses)
    if (n != -1 && n != 2) return std::nullopt;
  // The surface's volume (divergence theorem, about its first point, which
  // keeps the terms as small as the cavity; the sign is the orientation's).
  double enclosed = 0;
  for (const auto& t : triangles) enclosed += tetrahedron_volume(points[0], points[t[0]], points[t[1]], points[t[2]]);
  if (std::abs(std::abs(enclosed) - volume) > 1e-9 * volume + 1e-300) return std::nullopt;
  return result;
}

}  // namespace lm
