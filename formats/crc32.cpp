#include "formats/crc32.hpp"

#include <array>

namespace lm {
namespace {

// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, init and final xor ~0),
// eight bytes per step ("slicing by 8": table k maps a byte to its CRC after k
// more zero bytes), because meshes run to gigabytes and one table lookup per
// byte would cost seconds.
struct Crc32Tables {
  std::array<std::array<std::uint32_t, 256>, 8> t{};
  Crc32Tables() {
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1U) ? (0xEDB88320U ^ (c >> 1)) : (c >> 1);
      t[0][i] = c;
    }
    for (int k = 1; k < 8; ++k)
      for (std::uint32_t i = 0; i < 256; ++i) t[k][i] = (t[k - 1][i] >> 8) ^ t[0][t[k - 1][i] & 0xFFU];
  }
};

}  // namespace

// Continues a CRC over DATA; start with state 0xFFFFFFFF, finish with ~state.
std::uint32_t crc32_update(std::uint32_t crc, const char* data, std::size_t size) {
  static const Crc32Tables tables;
  const auto& t = tables.t;
  const auto* p = reinterpret_cast<const unsigned char*>(data);
  while (size >= 8) {
    const std::uint32_t lo = crc ^ (std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 | std::uint32_t(p[2]) << 16 |
                                    std::uint32_t(p[3]) << 24);
    crc = t[7][lo & 0xFFU] ^ t[6][(lo >> 8) & 0xFFU] ^ t[5][(lo >> 16) & 0xFFU] ^ t[4][lo >> 24] ^ t[3][p[4]] ^
          t[2][p[5]] ^ t[1][p[6]] ^ t[0][p[7]];
    p += 8;
    size -= 8;
  }
  while (size-- > 0) crc = t[0][(crc ^ *p++) & 0xFFU] ^ (crc >> 8);
  return crc;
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
