// sha256.hpp — SHA-256 (FIPS 180-4), written for levelmesh so that provenance
// digests of inputs and outputs need no external crypto library.
//
// Contract: digests are bit-exact FIPS 180-4 SHA-256 of the bytes given, for
// messages shorter than 2^61 bytes. Hex strings are 64 lowercase characters.
// A Sha256 object is not thread-safe; use one object per thread.
#pragma once

#include <array>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <thread>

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
  // Mixes the COUNT 64-byte blocks at BLOCKS into state_, in order (the
  // FIPS 180-4 compression), with the SHA extensions where the CPU has them.
  void compress(const std::uint8_t* blocks, std::size_t count);
  // One block, without the SHA extensions.
  void compress_portable(const std::uint8_t* block);

  std::array<std::uint32_t, 8> state_;   // running hash H0..H7
  std::array<std::uint8_t, 64> buffer_;  // bytes of the current partial block
  std::size_t buffered_ = 0;             // how many bytes of buffer_ are in use
  std::uint64_t total_bytes_ = 0;        // message length so far, in bytes
  bool finished_ = false;                // finish() has consumed the state
};

// A Sha256 fed on a thread of its own, so that a reader can hash a file's
// bytes while it parses them (a gigabyte mesh costs about 0.8 s of SHA-256,
// more than the parse). Pieces are hashed in the order they are given. Use
// from one thread; when no thread can be had, pieces are hashed at once.
class BackgroundSha256 {
 public:
  BackgroundSha256();
  // Stops the thread, dropping pieces not yet hashed (after an error).
  ~BackgroundSha256();
  BackgroundSha256(const BackgroundSha256&) = delete;
  BackgroundSha256& operator=(const BackgroundSha256&) = delete;

  // Appends N bytes at DATA without copying them: they must stay valid and
  // unchanged until drain() (or finish_hex()) returns.
  void add_borrowed(const void* data, std::size_t n);
  // Appends a copy of the N bytes at DATA; waits while more than 64 MiB of
  // copies are queued, so a fast producer does not pile up memory.
  void add_copy(const void* data, std::size_t n);
  // Waits until every piece given so far is hashed.
  void drain();
  // drain(), then the digest of all pieces, as 64 lowercase hex characters.
  // Once only.
  std::string finish_hex();

 private:
  struct Piece {
    const char* data = nullptr;
    std::size_t size = 0;
    std::string copy;  // the bytes, when the piece was copied
  };
  void work();

  Sha256 hasher_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Piece> queue_;
  std::size_t copied_bytes_ = 0;  // bytes of copies in queue_
  bool busy_ = false;             // the thread is hashing a piece taken off queue_
  bool stop_ = false;
  std::thread thread_;  // last: started after every other member exists
};

// Digest of the n bytes at data, as 64 lowercase hex characters.
std::string sha256_hex(const void* data, std::size_t n);

// Digest of the whole file at path, as 64 lowercase hex characters. Reads the
// file in 1 MiB chunks, so memory use does not grow with the file size.
// Throws lm::BadInputError("PATH: cannot read: <strerror>; check the path") if
// the file cannot be opened or a read fails (e.g. missing file, directory).
std::string sha256_file_hex(const std::string& path);

}  // namespace lm
