// sha256.cpp — FIPS 180-4 SHA-256. Written from the standard's description
// (sections 4.1.2, 4.2.2, 5.1.1, 5.3.3 and 6.2); verified against the NIST
// example vectors in tests/unit/libcommon/test_sha256.cpp.
#include "libcommon/sha256.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <system_error>
#include <utility>
#include <vector>

#include "libcommon/errors.hpp"

#if defined(__x86_64__)
#include <cpuid.h>
#include <immintrin.h>
#endif

namespace lm {
namespace {

// FIPS 180-4 4.2.2: the first 32 bits of the fractional parts of the cube
// roots of the first 64 primes.
constexpr std::uint32_t kRoundConstants[64] = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
};

// FIPS 180-4 5.3.3: the first 32 bits of the fractional parts of the square
// roots of the first 8 primes.
constexpr std::array<std::uint32_t, 8> kInitialState = {
    0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19,
};

constexpr std::size_t kBlockBytes = 64;
constexpr std::size_t kFileChunkBytes = std::size_t{1} << 20;

inline std::uint32_t rotate_right(std::uint32_t v, int bits) {
  return (v >> bits) | (v << (32 - bits));
}

// SHA-256 is defined on big-endian words, independent of the host byte order.
inline std::uint32_t load_big_endian(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         std::uint32_t{p[3]};
}

std::string to_hex(const std::array<std::uint8_t, 32>& digest) {
  static const char kDigits[] = "0123456789abcdef";
  std::string hex(64, '0');
  for (std::size_t i = 0; i < digest.size(); ++i) {
    hex[2 * i] = kDigits[digest[i] >> 4];
    hex[2 * i + 1] = kDigits[digest[i] & 0xf];
  }
  return hex;
}

[[noreturn]] void throw_unreadable(const std::string& path, int error_number) {
  throw BadInputError(path + ": cannot read: " + std::strerror(error_number) + "; check the path");
}

#if defined(__x86_64__)
// The same compression with the x86 SHA extensions (Intel's SHA-NI: two rounds
// per instruction), about ten times the speed of the portable code; the
// provenance digest of every input is on each tool's critical path. The
// instructions keep the state as the word pairs ABEF and CDGH; the schedule
// is W[4j..4j+3] = msg2(msg1(W[4j-16..], W[4j-12..]) + W[4j-7..4j-4], W[4j-4..]).
// COUNT blocks in one call, the state kept in that form between them and the
// schedule as a rolling window of four vectors: the rounds are one chain of
// dependent instructions, and converting and storing the state per block,
// with the schedule in an array, added to it: 1.95 GB/s against 2.2 GB/s on
// one core here (OpenSSL: 2.1).
__attribute__((target("sha,sse4.1"))) void compress_sha_ni(std::uint32_t* state, const std::uint8_t* blocks,
                                                           std::size_t count) {
  const __m128i byte_swap = _mm_set_epi64x(0x0c0d0e0f08090a0bULL, 0x0405060700010203ULL);
  const auto load = [](const void* p) { return _mm_loadu_si128(static_cast<const __m128i*>(p)); };
  __m128i dcba = _mm_shuffle_epi32(load(state), 0xB1);     // CDAB
  __m128i hgfe = _mm_shuffle_epi32(load(state + 4), 0x1B); // EFGH
  __m128i abef = _mm_alignr_epi8(dcba, hgfe, 8);            // ABEF
  __m128i cdgh = _mm_blend_epi16(hgfe, dcba, 0xF0);         // CDGH
  for (; count > 0; --count, blocks += kBlockBytes) {
    const __m128i abef_start = abef, cdgh_start = cdgh;
    __m128i w0 = _mm_shuffle_epi8(load(blocks), byte_swap), w1 = _mm_shuffle_epi8(load(blocks + 16), byte_swap);
    __m128i w2 = _mm_shuffle_epi8(load(blocks + 32), byte_swap), w3 = _mm_shuffle_epi8(load(blocks + 48), byte_swap);
#pragma GCC unroll 16
    for (int j = 0; j < 16; ++j) {
      const __m128i k = _mm_add_epi32(w0, load(kRoundConstants + 4 * j));
      cdgh = _mm_sha256rnds2_epu32(cdgh, abef, k);
      abef = _mm_sha256rnds2_epu32(abef, cdgh, _mm_shuffle_epi32(k, 0x0E));
      // The four words after W3's (unused past the last group; cheaper than a branch).
      const __m128i next = _mm_sha256msg2_epu32(_mm_add_epi32(_mm_sha256msg1_epu32(w0, w1), _mm_alignr_epi8(w3, w2, 4)), w3);
      w0 = w1;
      w1 = w2;
      w2 = w3;
      w3 = next;
    }
    abef = _mm_add_epi32(abef, abef_start);
    cdgh = _mm_add_epi32(cdgh, cdgh_start);
  }
  const __m128i feba = _mm_shuffle_epi32(abef, 0x1B);
  const __m128i dchg = _mm_shuffle_epi32(cdgh, 0xB1);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(state), _mm_blend_epi16(feba, dchg, 0xF0));      // DCBA
  _mm_storeu_si128(reinterpret_cast<__m128i*>(state + 4), _mm_alignr_epi8(dchg, feba, 8));     // HGFE
}

// CPUID: SSE4.1 is leaf 1 ECX bit 19, the SHA extensions leaf 7 EBX bit 29
// (asked directly: not every compiler's __builtin_cpu_supports knows "sha").
bool has_sha_ni() {
  static const bool yes = [] {
    unsigned a = 0, b = 0, c = 0, d = 0;
    if (!__get_cpuid(1, &a, &b, &c, &d) || !((c >> 19) & 1u)) return false;
    if (!__get_cpuid_count(7, 0, &a, &b, &c, &d)) return false;
    return bool((b >> 29) & 1u);
  }();
  return yes;
}
#endif

}  // namespace

Sha256::Sha256() : state_(kInitialState), buffer_{} {}

void Sha256::compress(const std::uint8_t* blocks, std::size_t count) {
#if defined(__x86_64__)
  if (has_sha_ni()) {
    compress_sha_ni(state_.data(), blocks, count);
    return;
  }
#endif
  for (; count > 0; --count, blocks += kBlockBytes) compress_portable(blocks);
}

void Sha256::compress_portable(const std::uint8_t* block) {
  // Message schedule (6.2.2 step 1), expanded in full: 256 bytes on the stack
  // is cheaper than the index juggling of a rolling 16-word window.
  std::uint32_t w[64];
  for (int t = 0; t < 16; ++t) w[t] = load_big_endian(block + 4 * t);
  for (int t = 16; t < 64; ++t) {
    const std::uint32_t s0 =
        rotate_right(w[t - 15], 7) ^ rotate_right(w[t - 15], 18) ^ (w[t - 15] >> 3);
    const std::uint32_t s1 =
        rotate_right(w[t - 2], 17) ^ rotate_right(w[t - 2], 19) ^ (w[t - 2] >> 10);
    w[t] = w[t - 16] + s0 + w[t - 7] + s1;
  }

  std::uint32_t a = state_[0], b = state_[1], c = state_[2], d = state_[3];
  std::uint32_t e = state_[4], f = state_[5], g = state_[6], h = state_[7];
  for (int t = 0; t < 64; ++t) {
    const std::uint32_t big_sigma1 = rotate_right(e, 6) ^ rotate_right(e, 11) ^ rotate_right(e, 25);
    const std::uint32_t choose = (e & f) ^ (~e & g);
    const std::uint32_t t1 = h + big_sigma1 + choose + kRoundConstants[t] + w[t];
    const std::uint32_t big_sigma0 = rotate_right(a, 2) ^ rotate_right(a, 13) ^ rotate_right(a, 22);
    const std::uint32_t majority = (a & b) ^ (a & c) ^ (b & c);
    const std::uint32_t t2 = big_sigma0 + majority;
    h = g;
    g = f;
    f = e;
    e = d + t1;
    d = c;
    c = b;
    b = a;
    a = t1 + t2;
  }
  state_[0] += a;
  state_[1] += b;
  state_[2] += c;
  state_[3] += d;
  state_[4] += e;
  state_[5] += f;
  state_[6] += g;
  state_[7] += h;
}

void Sha256::update(const void* data, std::size_t n) {
  if (finished_) {
    throw InternalError("Sha256::update called after finish(); use a new Sha256 per message");
  }
  if (n == 0) return;  // also makes update(nullptr, 0) safe
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  total_bytes_ += n;

  // Top up a partial block first, so full blocks can then be compressed
  // straight from the caller's memory without copying.
  if (buffered_ > 0) {
    const std::size_t take = std::min(n, kBlockBytes - buffered_);
    std::memcpy(buffer_.data() + buffered_, bytes, take);
    buffered_ += take;
    bytes += take;
    n -= take;
    if (buffered_ < kBlockBytes) return;
    compress(buffer_.data(), 1);
    buffered_ = 0;
  }
  const std::size_t full_blocks = n / kBlockBytes;
  compress(bytes, full_blocks);
  bytes += full_blocks * kBlockBytes;
  n -= full_blocks * kBlockBytes;
  if (n > 0) {
    std::memcpy(buffer_.data(), bytes, n);
    buffered_ = n;
  }
}

std::array<std::uint8_t, 32> Sha256::finish() {
  if (finished_) {
    throw InternalError("Sha256::finish called twice; use a new Sha256 per message");
  }
  // Padding (5.1.1): one 1 bit, zeros up to 56 mod 64 bytes, then the message
  // length in bits as a 64-bit big-endian integer. If fewer than 8 bytes are
  // left after the 0x80 marker, the length spills into an extra block.
  const std::uint64_t total_bits = total_bytes_ * 8;
  buffer_[buffered_++] = 0x80;
  if (buffered_ > kBlockBytes - 8) {
    std::memset(buffer_.data() + buffered_, 0, kBlockBytes - buffered_);
    compress(buffer_.data(), 1);
    buffered_ = 0;
  }
  std::memset(buffer_.data() + buffered_, 0, kBlockBytes - 8 - buffered_);
  for (int i = 0; i < 8; ++i) {
    buffer_[kBlockBytes - 1 - i] = static_cast<std::uint8_t>(total_bits >> (8 * i));
  }
  compress(buffer_.data(), 1);
  finished_ = true;

  std::array<std::uint8_t, 32> digest;
  for (std::size_t i = 0; i < state_.size(); ++i) {
    digest[4 * i] = static_cast<std::uint8_t>(state_[i] >> 24);
    digest[4 * i + 1] = static_cast<std::uint8_t>(state_[i] >> 16);
    digest[4 * i + 2] = static_cast<std::uint8_t>(state_[i] >> 8);
    digest[4 * i + 3] = static_cast<std::uint8_t>(state_[i]);
  }
  return digest;
}

std::string Sha256::finish_hex() { return to_hex(finish()); }

std::string sha256_hex(const void* data, std::size_t n) {
  Sha256 hasher;
  hasher.update(data, n);
  return hasher.finish_hex();
}

std::string sha256_file_hex(const std::string& path) {
  // unique_ptr with fclose: the file is closed on every exit path, including
  // the throws below.
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "rb"),
                                                       &std::fclose);
  if (!file) throw_unreadable(path, errno);

  // Heap buffer: 1 MiB is too large for a thread's stack.
  std::vector<unsigned char> chunk(kFileChunkBytes);
  Sha256 hasher;
  for (;;) {
    errno = 0;
    const std::size_t got = std::fread(chunk.data(), 1, chunk.size(), file.get());
    hasher.update(chunk.data(), got);
    if (got < chunk.size()) {
      // A short read is either end of file or an error (e.g. EISDIR when the
      // path names a directory, which fopen accepts on POSIX).
      if (std::ferror(file.get())) throw_unreadable(path, errno != 0 ? errno : EIO);
      break;
    }
  }
  return hasher.finish_hex();
}

BackgroundSha256::BackgroundSha256() {
  try {
    thread_ = std::thread([this] { work(); });
  } catch (const std::system_error&) {
    // No thread: add_* hash at once (see there).
  }
}

BackgroundSha256::~BackgroundSha256() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  changed_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void BackgroundSha256::add_borrowed(const void* data, std::size_t n) {
  if (n == 0) return;
  if (!thread_.joinable()) return hasher_.update(data, n);  // no thread: at once
  {
    std::lock_guard<std::mutex> lock(mutex_);
    queue_.push_back({static_cast<const char*>(data), n, {}});
  }
  changed_.notify_all();
}

void BackgroundSha256::add_copy(const void* data, std::size_t n) {
  if (n == 0) return;
  if (!thread_.joinable()) return hasher_.update(data, n);  // no thread: at once
  constexpr std::size_t kMaxCopied = std::size_t{64} << 20;
  Piece piece{nullptr, n, std::string(static_cast<const char*>(data), n)};
  {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [&] { return copied_bytes_ == 0 || copied_bytes_ + n <= kMaxCopied; });
    copied_bytes_ += n;
    queue_.push_back(std::move(piece));
  }
  changed_.notify_all();
}

void BackgroundSha256::drain() {
  if (!thread_.joinable()) return;
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [&] { return queue_.empty() && !busy_; });
}

std::string BackgroundSha256::finish_hex() {
  drain();
  return hasher_.finish_hex();
}

void BackgroundSha256::work() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    changed_.wait(lock, [&] { return stop_ || !queue_.empty(); });
    if (stop_) return;
    Piece piece = std::move(queue_.front());
    queue_.pop_front();
    busy_ = true;
    lock.unlock();
    hasher_.update(piece.copy.empty() ? piece.data : piece.copy.data(), piece.size);
    lock.lock();
    busy_ = false;
    if (!piece.copy.empty()) copied_bytes_ -= piece.size;
    changed_.notify_all();
  }
}

}  // namespace lm
