#include "formats/crc32.hpp"

#include <zlib.h>

#include <algorithm>
#include <array>

namespace lm {

// The bytes go through zlib's crc32, the same CRC (IEEE, reflected 0xEDB88320)
// computed several words at a time: 4.5 GB/s here against 2.2 for our own
// slicing-by-8 tables, and meshes run to gigabytes, read and written by every
// tool. zlib works on finished values (it applies the initial and final xor
// itself), so the running state is complemented on the way in and out.
std::uint32_t crc32_update(std::uint32_t crc, const char* data, std::size_t size) {
  uLong value = ~crc & 0xFFFFFFFFUL;
  const auto* p = reinterpret_cast<const Bytef*>(data);
  while (size > 0) {
    // zlib's length is an unsigned int: feed it at most 1 GiB at a time.
    const std::size_t n = std::min<std::size_t>(size, std::size_t{1} << 30);
    value = ::crc32(value, p, static_cast<uInt>(n));
    p += n;
    size -= n;
  }
  return ~static_cast<std::uint32_t>(value);
}

std::uint32_t crc32(const char* data, std::size_t size) {
  return crc32_update(0xFFFFFFFFU, data, size) ^ 0xFFFFFFFFU;
}

namespace {

// CRC-32 is linear over GF(2): appending n zero bits to a message multiplies
// its register by the n-th power of the one-bit shift matrix. A matrix is 32
// columns (the image of each register bit).
using Gf2Matrix = std::array<std::uint32_t, 32>;

std::uint32_t times(const Gf2Matrix& m, std::uint32_t v) {
  std::uint32_t out = 0;
  for (int bit = 0; v != 0; ++bit, v >>= 1)
    if (v & 1U) out ^= m[bit];
  return out;
}

Gf2Matrix squared(const Gf2Matrix& m) {
  Gf2Matrix out;
  for (int bit = 0; bit < 32; ++bit) out[bit] = times(m, m[bit]);
  return out;
}

}  // namespace

std::uint32_t crc32_combine(std::uint32_t crc_a, std::uint32_t crc_b, std::uint64_t length_b) {
  if (length_b == 0) return crc_a;
  // The shift by one zero bit: bit 0 feeds the polynomial back, the others
  // move down one place.
  Gf2Matrix shift;
  shift[0] = 0xEDB88320U;
  for (int bit = 1; bit < 32; ++bit) shift[bit] = std::uint32_t{1} << (bit - 1);
  // Square up to one zero byte (8 bits), then walk the bits of length_b,
  // squaring once per bit: the matrix is then the shift by 8 * 2^k bits.
  Gf2Matrix power = squared(squared(squared(shift)));
  // A finished CRC carries the final xor; the register of "A then zeros" is
  // the shifted register of A, and the xors of the init and final values
  // cancel in the combination below.
  std::uint32_t state = crc_a;
  for (std::uint64_t n = length_b; n != 0; n >>= 1) {
    if (n & 1U) state = times(power, state);
    power = squared(power);
  }
  return state ^ crc_b;
}

}  // namespace lm
