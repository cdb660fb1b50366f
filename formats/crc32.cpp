#include "formats/crc32.hpp"

#include <zlib.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <array>

namespace lm {

namespace {

// zlib's crc32, the same CRC (IEEE, reflected 0xEDB88320) computed several
// words at a time: 4.5-6 GB/s here against 2.2 for our own slicing-by-8
// tables. zlib works on finished values (it applies the initial and final
// xor itself), so the running state is complemented on the way in and out.
std::uint32_t zlib_update(std::uint32_t crc, const unsigned char* p, std::size_t size) {
  uLong value = ~crc & 0xFFFFFFFFUL;
  while (size > 0) {
    // zlib's length is an unsigned int: feed it at most 1 GiB at a time.
    const std::size_t n = std::min<std::size_t>(size, std::size_t{1} << 30);
    value = ::crc32(value, p, static_cast<uInt>(n));
    p += n;
    size -= n;
  }
  return ~static_cast<std::uint32_t>(value);
}

#if defined(__x86_64__)
// Folding with carry-less multiplication (PCLMULQDQ), as Gopal et al. (Intel,
// 2009) describe for any CRC: 14 GB/s here against zlib's 6 on the same
// 256 MiB, on one core. Meshes run to gigabytes, and every tool reads or
// writes their checksums.
//
// The CRC of a message depends only on its polynomial modulo P (for a zero
// start register, and leading zero bytes change nothing). A 128-bit block A
// followed by D more bits can therefore be replaced by A x^D mod P added into
// the block D bits later. With A = H x^64 + L that is H (x^(D+64) mod P) +
// L (x^D mod P): two 64 x 32-bit carry-less products, of at most 96 bits.
// The bytes are reflected (a byte's lowest bit is its highest power), and a
// product of two reflected 64-bit operands is the reflected product times x:
// hence the constants x^(D+63) and x^(D-1), bit-reversed into the top half of
// a 64-bit operand. What is left after the last fold is a 16-byte block whose
// CRC (zero start) is the message's; zlib finishes it and the tail.

// x^N mod P, P = x^32 + 0x04C11DB7 (normal order: bit i is the power i).
constexpr std::uint32_t x_to_the_mod_p(int n) {
  std::uint32_t r = 1;  // x^0
  for (int i = 0; i < n; ++i) r = (r & 0x80000000U) ? (r << 1) ^ 0x04C11DB7U : r << 1;
  return r;
}
constexpr std::uint32_t reversed32(std::uint32_t v) {
  std::uint32_t r = 0;
  for (int i = 0; i < 32; ++i) r |= ((v >> i) & 1U) << (31 - i);
  return r;
}
// The operand that multiplies the high-power half (H) or the low-power half
// (L) of a block folded D bits on.
constexpr std::uint64_t fold_constant_for_high_half(int d) { return std::uint64_t(reversed32(x_to_the_mod_p(d + 63))) << 32; }
constexpr std::uint64_t fold_constant_for_low_half(int d) { return std::uint64_t(reversed32(x_to_the_mod_p(d - 1))) << 32; }

// The high-power half is the block's low 64 bits (its first eight bytes).
__attribute__((target("pclmul"))) inline __m128i folded(__m128i block, __m128i constants) {
  return _mm_xor_si128(_mm_clmulepi64_si128(block, constants, 0x00), _mm_clmulepi64_si128(block, constants, 0x11));
}

__attribute__((target("pclmul"))) std::uint32_t pclmul_update(std::uint32_t crc, const unsigned char* p,
                                                               std::size_t size) {
  static const __m128i by_one = _mm_set_epi64x(static_cast<long long>(fold_constant_for_low_half(128)),
                                               static_cast<long long>(fold_constant_for_high_half(128)));
  static const __m128i by_four = _mm_set_epi64x(static_cast<long long>(fold_constant_for_low_half(512)),
                                                static_cast<long long>(fold_constant_for_high_half(512)));
  const auto load = [](const unsigned char* at) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(at)); };
  // The start register joins the first four bytes; from then on the register is zero.
  __m128i x0 = _mm_xor_si128(load(p), _mm_cvtsi32_si128(static_cast<int>(crc)));
  std::size_t at = 16;
  if (size >= 64) {
    __m128i x1 = load(p + 16), x2 = load(p + 32), x3 = load(p + 48);
    for (at = 64; at + 64 <= size; at += 64) {
      x0 = _mm_xor_si128(folded(x0, by_four), load(p + at));
      x1 = _mm_xor_si128(folded(x1, by_four), load(p + at + 16));
      x2 = _mm_xor_si128(folded(x2, by_four), load(p + at + 32));
      x3 = _mm_xor_si128(folded(x3, by_four), load(p + at + 48));
    }
    x0 = _mm_xor_si128(folded(x0, by_one), x1);
    x0 = _mm_xor_si128(folded(x0, by_one), x2);
    x0 = _mm_xor_si128(folded(x0, by_one), x3);
  }
  for (; at + 16 <= size; at += 16) x0 = _mm_xor_si128(folded(x0, by_one), load(p + at));
  alignas(16) unsigned char last[16];
  _mm_store_si128(reinterpret_cast<__m128i*>(last), x0);
  return zlib_update(zlib_update(0, last, 16), p + at, size - at);
}

bool has_pclmul() {
  static const bool yes = __builtin_cpu_supports("pclmul");  // SSE2 is every x86-64's
  return yes;
}
#endif

}  // namespace

// Short pieces (the chunk headers, small arrays) go straight to zlib; a block
// of 16 bytes or more is folded.
std::uint32_t crc32_update(std::uint32_t crc, const char* data, std::size_t size) {
  const auto* p = reinterpret_cast<const unsigned char*>(data);
#if defined(__x86_64__)
  if (size >= 16 && has_pclmul()) return pclmul_update(crc, p, size);
#endif
  return zlib_update(crc, p, size);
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
