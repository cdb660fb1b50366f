// crc32.hpp — the CRC-32 of LMSH chunks (IEEE 802.3: reflected polynomial
// 0xEDB88320, initial value and final xor 0xFFFFFFFF; crc32("123456789") =
// 0xCBF43926), fast enough for gigabyte meshes, and combinable, so that ranks
// writing slices of one chunk can checksum their own bytes and one rank joins
// the pieces.
#pragma once

#include <cstddef>
#include <cstdint>

namespace lm {

// Continues a CRC over DATA: start from state 0xFFFFFFFF, finish with ~state.
std::uint32_t crc32_update(std::uint32_t state, const char* data, std::size_t size);

// The finished CRC-32 of DATA.
std::uint32_t crc32(const char* data, std::size_t size);

// The CRC-32 of A followed by B, from crc32(A), crc32(B) and B's length,
// in O(log length) steps without the bytes.
std::uint32_t crc32_combine(std::uint32_t crc_a, std::uint32_t crc_b, std::uint64_t length_b);

}  // namespace lm
