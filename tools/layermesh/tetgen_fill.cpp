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

// One surface through TetGen in the child, its answer to FD as [index, points
// count, tets count] (three uint64; counts 0: TetGen refused it), the points
// (3 doubles each), the tetrahedra (4 int32 each). False when FD is gone.
bool tetgen_one(int fd, std::uint64_t index, const ClosedSurface& surface, const std::string& switches) {
  std::uint64_t header[3] = {index, 0, 0};
  try {
    tetgenio in, out;
    in.firstnumber = 0;
    in.numberofpoints = int(surface.points.size());
    in.pointlist = new REAL[surface.points.size() * 3];
    for (std::size_t i = 0; i < surface.points.size(); ++i)
      for (int k = 0; k < 3; ++k) in.pointlist[3 * i + std::size_t(k)] = surface.points[i][std::size_t(k)];
    in.numberoffacets = int(surface.triangles.size());
    in.facetlist = new tetgenio::facet[surface.triangles.size()];
    for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
      tetgenio::facet& f = in.facetlist[t];
      tetgenio::init(&f);
      f.numberofpolygons = 1;
      f.polygonlist = new tetgenio::polygon[1];
      tetgenio::init(&f.polygonlist[0]);
      f.polygonlist[0].numberofvertices = 3;
      f.polygonlist[0].vertexlist = new int[3];
      for (int k = 0; k < 3; ++k) f.polygonlist[0].vertexlist[k] = int(surface.triangles[t][std::size_t(k)]);
    }
    std::vector<char> text(switches.begin(), switches.end());
    text.push_back('\0');
    tetrahedralize(text.data(), &in, &out);
    if (out.numberofcorners == 4 && out.numberofpoints > 0 && out.numberoftetrahedra > 0) {
      header[1] = std::uint64_t(out.numberofpoints), header[2] = std::uint64_t(out.numberoftetrahedra);
      return write_all(fd, header, sizeof header) &&
             write_all(fd, out.pointlist, sizeof(REAL) * 3 * std::size_t(out.numberofpoints)) &&
             write_all(fd, out.tetrahedronlist, sizeof(int) * 4 * std::size_t(out.numberoftetrahedra));
    }
  } catch (...) {
  }
  return write_all(fd, header, sizeof header);
}

// The child: surfaces FIRST .. end in order, each answer as it comes, so
// that a crash (or the alarm) costs only the surface it was on. Never returns.
[[noreturn]] void run_tetgen_child(int fd, const std::vector<ClosedSurface>& surfaces, std::size_t first,
                                   const std::string& switches, unsigned time_limit) {
  // Its failed assertions would print to the tool's stderr: the parent
  // counts the failure, and the report says how many cavities stayed empty.
  const int null_fd = ::open("/dev/null", O_WRONLY);
  if (null_fd >= 0) ::dup2(null_fd, 2), ::dup2(null_fd, 1), ::close(null_fd);
  for (std::size_t i = first; i < surfaces.size(); ++i) {
    ::alarm(time_limit);  // a TetGen that loops is killed, and read as a failure
    if (!tetgen_one(fd, i, surfaces[i], switches)) ::_exit(1);
  }
  ::close(fd);
  ::_exit(0);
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

// TetGen's answer for SURFACE, checked: the surface's points unchanged and
// first, indices in range, every tetrahedron turned positive, and the
// tetrahedra closing on the triangles with the surface's volume.
std::optional<Tetrahedra> checked(const ClosedSurface& surface, std::vector<Vec> points, const std::vector<int>& corners) {
  const std::size_t np = points.size(), nt = corners.size() / 4;
  if (np < surface.points.size() || nt == 0) return std::nullopt;
  for (std::size_t i = 0; i < surface.points.size(); ++i)
    if (points[i] != surface.points[i]) return std::nullopt;
  Tetrahedra result;
  result.points = std::move(points);
  result.tets.resize(nt);
  double volume = 0;
  for (std::size_t t = 0; t < nt; ++t) {
    for (int k = 0; k < 4; ++k) {
      const int v = corners[4 * t + std::size_t(k)];
      if (v < 0 || std::size_t(v) >= np) return std::nullopt;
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
    for (int skip = 0; skip < 4; ++skip) ++uses[triangle_key(tetrahedron_face(q, skip))];
  for (const auto& t : surface.triangles) {
    const auto it = uses.find(triangle_key(t));
    if (it == uses.end() || it->second != 1) return std::nullopt;
    it->second = -1;  // seen as a triangle
  }
  for (const auto& [face, n] : uses)
    if (n != -1 && n != 2) return std::nullopt;
  // The surface's volume (divergence theorem, about its first point, which
  // keeps the terms as small as the cavity; the sign is the orientation's).
  double enclosed = 0;
  for (const auto& t : surface.triangles)
    enclosed += tetrahedron_volume(surface.points[0], surface.points[t[0]], surface.points[t[1]], surface.points[t[2]]);
  if (std::abs(std::abs(enclosed) - volume) > 1e-9 * volume + 1e-300) return std::nullopt;
  return result;
}

}  // namespace

std::vector<std::optional<Tetrahedra>> tetrahedralise_closed_surfaces(const std::vector<ClosedSurface>& surfaces,
                                                                      double radius_edge, unsigned time_limit) {
  std::vector<std::optional<Tetrahedra>> results(surfaces.size());
  // p: a piecewise linear complex; Y: no point on it; q: quality inside;
  // Q: quiet; z: numbered from 0.
  const std::string switches = "pYzQq" + std::to_string(radius_edge);
  std::vector<std::uint8_t> done(surfaces.size(), 0);
  for (std::size_t i = 0; i < surfaces.size(); ++i)
    if (surfaces[i].points.size() < 4 || surfaces[i].triangles.size() < 4) done[i] = 1;
  // One child for all of them (a fork of a large process costs tens of
  // milliseconds); after a crash, a new one from the surface after it.
  std::size_t first = 0;
  while (first < surfaces.size()) {
    while (first < surfaces.size() && done[first]) ++first;
    if (first == surfaces.size()) break;
    int pipe_ends[2];
    if (::pipe(pipe_ends) != 0) break;
    const pid_t child = ::fork();
    if (child < 0) {
      ::close(pipe_ends[0]), ::close(pipe_ends[1]);
      break;
    }
    if (child == 0) {
      ::close(pipe_ends[0]);
      run_tetgen_child(pipe_ends[1], surfaces, first, switches, time_limit);
    }
    ::close(pipe_ends[1]);
    const std::string bytes = read_all(pipe_ends[0]);  // read while it writes: a pipe holds 64 KiB
    ::close(pipe_ends[0]);
    int status = 0;
    while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {
    }
    // The answers that came whole, in order.
    std::size_t at = 0, next = first;
    for (;;) {
      std::uint64_t header[3];
      if (bytes.size() - at < sizeof header) break;
      std::memcpy(header, bytes.data() + at, sizeof header);
      const std::uint64_t index = header[0], np = header[1], nt = header[2];
      if (index != next || np > (std::uint64_t(1) << 31) || nt > (std::uint64_t(1) << 31)) break;
      const std::uint64_t size = sizeof header + np * 3 * sizeof(double) + nt * 4 * sizeof(int);
      if (bytes.size() - at < size) break;
      if (np > 0 && nt > 0) {
        std::vector<Vec> points(np);
        std::vector<int> corners(nt * 4);
        std::memcpy(points.data(), bytes.data() + at + sizeof header, np * 3 * sizeof(double));
        std::memcpy(corners.data(), bytes.data() + at + sizeof header + np * 3 * sizeof(double), nt * 4 * sizeof(int));
        results[index] = checked(surfaces[index], std::move(points), corners);
      }
      done[index] = 1;
      at += size;
      next = std::size_t(index) + 1;
    }
    const bool finished = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    // The surface it was on when it died (or hung) fails; the rest go to a
    // new child. A child that ended well answered every one.
    if (!finished && next < surfaces.size()) done[next] = 1;
    first = next;
    if (finished) break;
  }
  return results;
}

std::optional<Tetrahedra> tetrahedralise_closed_surface(const std::vector<Vec>& points,
                                                        const std::vector<std::array<std::uint32_t, 3>>& triangles,
                                                        double radius_edge, unsigned time_limit) {
  return tetrahedralise_closed_surfaces({ClosedSurface{points, triangles}}, radius_edge, time_limit).front();
}

}  // namespace lm
