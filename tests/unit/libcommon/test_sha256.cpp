// Tests for libcommon/sha256: NIST FIPS 180-4 example vectors, padding edge
// cases, streaming versus one-shot hashing, and file hashing.
#include "libcommon/sha256.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "libcommon/errors.hpp"

namespace {

std::string hex_of(const std::string& message) {
  return lm::sha256_hex(message.data(), message.size());
}

// Bytes that vary with position, so a misplaced chunk would change the digest.
std::vector<unsigned char> patterned_bytes(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<unsigned char> bytes(n);
  for (auto& b : bytes) b = static_cast<unsigned char>(rng());
  return bytes;
}

TEST(Sha256, NistEmptyMessage) {
  EXPECT_EQ(hex_of(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(lm::sha256_hex(nullptr, 0), hex_of(""));
}

TEST(Sha256, NistAbc) {
  EXPECT_EQ(hex_of("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(Sha256, Nist448BitMessage) {
  EXPECT_EQ(hex_of("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Sha256, Nist896BitMessage) {
  EXPECT_EQ(hex_of("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmno"
                   "pqklmnopqrlmnopqrsmnopqrstnopqrstu"),
            "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
}

TEST(Sha256, NistMillionAInUnevenChunks) {
  const std::string a_block(1000, 'a');
  lm::Sha256 hasher;
  std::size_t fed = 0;
  std::size_t chunk = 1;
  // Chunk sizes 1, 2, 3, ... cross block boundaries at every possible offset.
  while (fed < 1000000) {
    const std::size_t n = std::min({chunk, a_block.size(), std::size_t{1000000} - fed});
    hasher.update(a_block.data(), n);
    fed += n;
    chunk = chunk % 997 + 1;
  }
  EXPECT_EQ(hasher.finish_hex(),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

// Lengths around the 55/56-byte padding boundary and whole blocks; expected
// digests from an independent implementation (Python hashlib).
TEST(Sha256, PaddingBoundaries) {
  struct Case {
    std::size_t length;
    const char* hex;
  };
  const Case cases[] = {
      {55, "9f4390f8d30c2dd92ec9f095b65e2b9ae9b0a925a5258e241c9f1e910f734318"},
      {56, "b35439a4ac6f0948b6d6f9e3c6af0f5f590ce20f1bde7090ef7970686ec6738a"},
      {63, "7d3e74a05d7db15bce4ad9ec0658ea98e3f06eeecf16b4c6fff2da457ddc2f34"},
      {64, "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb"},
      {65, "635361c48bb9eab14198e76ea8ab7f1a41685d6ad62aa9146d301d4f17eb0ae0"},
      {119, "31eba51c313a5c08226adf18d4a359cfdfd8d2e816b13f4af952f7ea6584dcfb"},
      {120, "2f3d335432c70b580af0e8e1b3674a7c020d683aa5f73aaaedfdc55af904c21c"},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(hex_of(std::string(c.length, 'a')), c.hex) << "length " << c.length;
  }
}

TEST(Sha256, FinishReturnsBytesOfHex) {
  lm::Sha256 hasher;
  hasher.update("abc", 3);
  const std::array<std::uint8_t, 32> digest = hasher.finish();
  EXPECT_EQ(digest[0], 0xba);
  EXPECT_EQ(digest[1], 0x78);
  EXPECT_EQ(digest[31], 0xad);
}

// A megabyte of patterned bytes against Python's hashlib: the many-block path
// (the SHA extensions where the processor has them) over varied data.
TEST(Sha256, MegabyteMatchesAnIndependentDigest) {
  std::vector<unsigned char> bytes((std::size_t{1} << 20) + 17);
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<unsigned char>((i * 2654435761ULL) >> 13);
  EXPECT_EQ(lm::sha256_hex(bytes.data(), bytes.size()),
            "02e2aa4c07dfabb9c1364aa3130cc3a1c07fcae0af64c5dd4c015113e38cd30f");
}

TEST(Sha256, StreamingEqualsOneShotForRandomSplits) {
  std::mt19937_64 rng(20240601);
  for (int trial = 0; trial < 200; ++trial) {
    const std::size_t length = rng() % 600;
    const std::vector<unsigned char> bytes = patterned_bytes(length, trial);
    const std::string expected = lm::sha256_hex(bytes.data(), bytes.size());

    lm::Sha256 hasher;
    std::size_t pos = 0;
    while (pos < length) {
      // Include empty updates and runs longer than a block.
      const std::size_t n = std::min<std::size_t>(rng() % 150, length - pos);
      hasher.update(bytes.data() + pos, n);
      pos += n;
    }
    EXPECT_EQ(hasher.finish_hex(), expected) << "trial " << trial << ", length " << length;
  }
}

// The background hasher gives the one-shot digest for any mix of borrowed
// and copied pieces, including empty ones, pieces drained midway, and a
// producer that outruns the 64 MiB bound on queued copies.
TEST(Sha256, BackgroundEqualsOneShotForMixedPieces) {
  std::mt19937_64 rng(20261224);
  for (int trial = 0; trial < 50; ++trial) {
    const std::size_t length = rng() % 5000;
    const std::vector<unsigned char> bytes = patterned_bytes(length, trial);
    lm::BackgroundSha256 hasher;
    std::size_t pos = 0;
    while (pos < length) {
      const std::size_t n = std::min<std::size_t>(rng() % 700, length - pos);
      if (rng() % 2) hasher.add_borrowed(bytes.data() + pos, n);
      else hasher.add_copy(bytes.data() + pos, n);
      if (rng() % 7 == 0) hasher.drain();
      pos += n;
    }
    EXPECT_EQ(hasher.finish_hex(), lm::sha256_hex(bytes.data(), bytes.size())) << "trial " << trial;
  }
  const std::vector<unsigned char> big = patterned_bytes(std::size_t{3} << 20, 3);
  lm::BackgroundSha256 hasher;
  lm::Sha256 expected;
  for (int i = 0; i < 40; ++i) {  // 120 MiB of copies
    hasher.add_copy(big.data(), big.size());
    expected.update(big.data(), big.size());
  }
  EXPECT_EQ(hasher.finish_hex(), expected.finish_hex());
}

TEST(Sha256, FinishIsOnceOnly) {
  lm::Sha256 hasher;
  hasher.update("abc", 3);
  hasher.finish();
  EXPECT_THROW(hasher.finish(), lm::InternalError);
  EXPECT_THROW(hasher.finish_hex(), lm::InternalError);
  EXPECT_THROW(hasher.update("x", 1), lm::InternalError);
  EXPECT_THROW(hasher.update(nullptr, 0), lm::InternalError);
}

TEST(Sha256, FileHashEqualsMemoryHash) {
  // Larger than one 1 MiB read chunk and not a multiple of it.
  const std::vector<unsigned char> bytes = patterned_bytes((std::size_t{1} << 20) * 2 + 12345, 7);
  const std::string path = ::testing::TempDir() + "levelmesh_test_sha256_file.bin";
  {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
    ASSERT_TRUE(out.good()) << "cannot write " << path;
  }
  EXPECT_EQ(lm::sha256_file_hex(path), lm::sha256_hex(bytes.data(), bytes.size()));
  std::remove(path.c_str());
}

TEST(Sha256, EmptyFile) {
  const std::string path = ::testing::TempDir() + "levelmesh_test_sha256_empty.bin";
  { std::ofstream out(path, std::ios::binary); }
  EXPECT_EQ(lm::sha256_file_hex(path),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  std::remove(path.c_str());
}

TEST(Sha256, MissingFileIsBadInput) {
  const std::string path = ::testing::TempDir() + "levelmesh_test_sha256_no_such_file.bin";
  std::remove(path.c_str());
  try {
    lm::sha256_file_hex(path);
    FAIL() << "expected lm::BadInputError";
  } catch (const lm::BadInputError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(path + ": cannot read: ", 0), 0u) << message;
    EXPECT_NE(message.find("; check the path"), std::string::npos) << message;
    EXPECT_EQ(e.code(), lm::ExitCode::BadInput);
  }
}

TEST(Sha256, DirectoryIsBadInput) {
  EXPECT_THROW(lm::sha256_file_hex(::testing::TempDir()), lm::BadInputError);
}

}  // namespace
