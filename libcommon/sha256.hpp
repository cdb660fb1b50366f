// sha256.hpp — SHA-256 (FIPS 180-4), written for levelmesh so that provenance
// digests of inputs and outputs need no external crypto library.
//
// Contract: digests are bit-exact FIPS 180-4 SHA-256 of the bytes given, for
// messages shorter than 2^61 bytes. Hex strings are 64 lowercase characters.
// A Sha256 object is not thread-safe; use one object per thread.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

namespace lm {

// Incremental hasher: feed bytes with update() in any split, then call finish()
// exactly once. The digest depends only on the concatenated bytes, never on
// how they were split across update() calls.
class Sha256 {
 public:
  // Starts a new, empty message.
  Sha256();

  // Appends n bytes at data to the message. data may be null when n == 0.
  // Throws lm::InternalError if finish() or finish_hex() was already called.
  void update(const void* data, std::size_t n);

  // Pads the message and returns its 32-byte digest. May be called only once
  // per object: a second call (or any update() afterwards) throws
  // lm::InternalError, because the internal state has been consumed.
  std::array<std::uint8_t, 32> finish();

  // Same as finish(), as 64 lowercase hex characters; the same once-only rule
  // applies (finish() and finish_hex() share it).
  std::string finish_hex();

 private:
  // Mixes the 64 bytes at block into state_ (the FIPS 180-4 compression).
  void compress(const std::uint8_t* block);

  std::array<std::uint32_t, 8> state_;   // running hash H0..H7
  std::array<std::uint8_t, 64> buffer_;  // bytes of the current partial block
  std::size_t buffered_ = 0;             // how many bytes of buffer_ are in use
  std::uint64_t total_bytes_ = 0;        // message length so far, in bytes
  bool finished_ = false;                // finish() has consumed the state
};

// Digest of the n bytes at data, as 64 lowercase hex characters.
std::string sha256_hex(const void* data, std::size_t n);

// Digest of the whole file at path, as 64 lowercase hex characters. Reads the
// file in 1 MiB chunks, so memory use does not grow with the file size.
// Throws lm::BadInputError("PATH: cannot read: <strerror>; check the path") if
// the file cannot be opened or a read fails (e.g. missing file, directory).
std::string sha256_file_hex(const std::string& path);

}  // namespace lm
