// libcommon's atomic output, input reading, provenance and the zone table of
// formats: the pieces of the tool contract that the tool tests cannot see inside.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "formats/zones.hpp"
#include "libcommon/errors.hpp"
#include "libcommon/io.hpp"
#include "libcommon/provenance.hpp"
#include "libcommon/sha256.hpp"

namespace lm {
namespace {

namespace fs = std::filesystem;

// The tests' folder, one per process, removed when the process ends: each
// test removes what it made in it, but the folder itself stayed behind (67
// of them in /tmp after a week of runs).
fs::path scratch() {
  struct Root {
    fs::path dir;
    ~Root() {
      std::error_code ignored;
      fs::remove_all(dir, ignored);
    }
  };
  static const Root root{fs::temp_directory_path() / ("lm_io_test_" + std::to_string(::getpid()))};
  fs::create_directories(root.dir);
  return root.dir;
}

std::size_t entries(const fs::path& dir) {
  return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir), fs::directory_iterator()));
}

TEST(AtomicOutput, NothingAppearsBeforeCommitAndNothingStaysWithout) {
  const fs::path dir = scratch() / "a";
  fs::create_directories(dir);
  const std::string target = (dir / "out.bin").string();
  {
    AtomicOutput out(target);
    out.stream() << "half written";
    EXPECT_FALSE(fs::exists(target));
    EXPECT_TRUE(fs::exists(out.temporary_path()));
    // destroyed without commit, as when the tool throws
  }
  EXPECT_FALSE(fs::exists(target));
  EXPECT_EQ(entries(dir), 0u) << "the temporary must be gone";
  {
    AtomicOutput out(target);
    out.stream() << "complete";
    out.commit();
  }
  std::ifstream in(target);
  std::string text;
  std::getline(in, text);
  EXPECT_EQ(text, "complete");
  EXPECT_EQ(entries(dir), 1u);
  fs::remove_all(dir);
}

TEST(AtomicOutput, ReplacingKeepsTheOldFileUntilCommit) {
  const fs::path dir = scratch() / "b";
  fs::create_directories(dir);
  const std::string target = (dir / "out.txt").string();
  write_output_atomically(target, "old\n", false);
  {
    AtomicOutput out(target, false);
    out.stream() << "new\n";
    std::ifstream in(target);
    std::string text;
    std::getline(in, text);
    EXPECT_EQ(text, "old");
  }
  std::ifstream in(target);
  std::string text;
  std::getline(in, text);
  EXPECT_EQ(text, "old") << "an uncommitted output must not replace the old file";
  fs::remove_all(dir);
}

TEST(AtomicOutput, MissingFolderIsABadInputWithTheReason) {
  try {
    AtomicOutput out("/nonexistent-folder-lm/out.vdb");
    FAIL() << "no error";
  } catch (const BadInputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-folder-lm/out.vdb"), std::string::npos);
  }
}

TEST(ReadInput, NamesThePathWhenItCannotBeRead) {
  EXPECT_THROW(read_input_bytes("/nonexistent-lm-input.stl"), BadInputError);
  EXPECT_THROW(read_input_bytes(fs::temp_directory_path().string()), BadInputError);
  const fs::path file = scratch() / "c.txt";
  write_output_atomically(file.string(), "abc", false);
  EXPECT_EQ(read_input_bytes(file.string()), "abc");
  fs::remove(file);
}

// A file read whole (onto huge pages) gives the bytes read_input_bytes
// reads, an empty file no bytes, and a missing file or a directory the same
// errors; a file replaced by rename while held keeps the old bytes.
TEST(ReadInput, WholeInputIsTheFilesBytes) {
  EXPECT_THROW(InputBytes("/nonexistent-lm-input.lmsh"), BadInputError);
  EXPECT_THROW(InputBytes(fs::temp_directory_path().string()), BadInputError);
  const fs::path file = scratch() / "mapped.bin";
  std::string content(3 << 20, '\0');
  for (std::size_t i = 0; i < content.size(); ++i) content[i] = char(i * 2654435761u >> 11);
  write_output_atomically(file.string(), content, true);
  {
    const InputBytes held(file.string());
    EXPECT_EQ(held.view(), content);
    write_output_atomically(file.string(), "replaced", true);
    EXPECT_EQ(held.view(), content);
  }
  EXPECT_EQ(InputBytes(file.string()).view(), "replaced");
  write_output_atomically(file.string(), "", true);
  EXPECT_TRUE(InputBytes(file.string()).view().empty());
  fs::remove(file);
}

TEST(Provenance, RoundTripsThroughJsonWithHistory) {
  Provenance inner;
  inner.tool = "stl2sdf";
  inner.version = "0.1.0";
  inner.command_line = "stl2sdf a.stl";
  inner.add_input("a.stl", "abc");
  Provenance p;
  p.tool = "sdfedit";
  p.version = "0.1.0";
  p.command_line = join_command_line(3, std::array<const char*, 3>{"sdfedit", "--union", "it's here"}.data());
  p.add_input("-", "");
  p.history.push_back(inner.to_json());
  const Provenance q = Provenance::from_json(p.to_json());
  EXPECT_EQ(q.tool, "sdfedit");
  EXPECT_EQ(q.command_line, "sdfedit --union 'it'\\''s here'");
  ASSERT_EQ(q.inputs.size(), 1u);
  EXPECT_EQ(q.inputs[0].sha256, sha256_hex("", 0));
  ASSERT_EQ(q.history.size(), 1u);
  EXPECT_EQ(Provenance::from_json(q.history[0]).inputs[0].sha256, sha256_hex("abc", 3));
  EXPECT_EQ(p.to_json(), q.to_json()) << "deterministic: same record, same text";
  EXPECT_THROW(Provenance::from_json("{\"tool\": 3}"), BadInputError);
  EXPECT_THROW(Provenance::from_json("not json"), BadInputError);
}

// The digest taken beside the parse is the one add_input takes; a parse that
// throws leaves no input recorded and its error comes out unchanged.
TEST(Provenance, DigestTakenWhileTheInputIsParsed) {
  const std::string bytes(3 << 20, 'x');
  Provenance p;
  bool parsed = false;
  p.add_input_while("big.lmsh", bytes, [&] { parsed = true; });
  EXPECT_TRUE(parsed);
  ASSERT_EQ(p.inputs.size(), 1u);
  EXPECT_EQ(p.inputs[0].path, "big.lmsh");
  EXPECT_EQ(p.inputs[0].sha256, sha256_hex(bytes.data(), bytes.size()));
  EXPECT_THROW(p.add_input_while("bad.lmsh", bytes, [] { throw BadInputError("bad.lmsh: truncated"); }),
               BadInputError);
  EXPECT_EQ(p.inputs.size(), 1u);
  p.add_input_while("", "", [] {});
  EXPECT_EQ(p.inputs.back().path, "-");
  EXPECT_EQ(p.inputs.back().sha256, sha256_hex("", 0));
}

TEST(Zones, SpecsTablesAndTypes) {
  const SurfaceSpec s = parse_surface_spec("blade.stl.gz:dust_hole:velocity-inlet");
  EXPECT_EQ(s.path, "blade.stl.gz");
  EXPECT_EQ(s.zone, "dust_hole");
  EXPECT_EQ(s.bc_type, "velocity-inlet");
  EXPECT_EQ(parse_surface_spec("part.obj").zone, "");
  EXPECT_THROW(parse_surface_spec("a.stl:bad name"), UsageError);
  EXPECT_THROW(parse_surface_spec("a.stl:z:nonsense"), UsageError);
  EXPECT_THROW(parse_surface_spec(":z"), UsageError);
  ZoneTable t;
  EXPECT_EQ(t.add("tip"), 0);
  EXPECT_EQ(t.add("hole", "velocity-inlet"), 1);
  EXPECT_EQ(t.add("tip"), 0);
  EXPECT_THROW(t.add("hole", "wall"), UsageError);
  const ZoneTable u = ZoneTable::from_json(t.to_json(), "x.vdb");
  ASSERT_EQ(u.zones().size(), 2u);
  EXPECT_EQ(u.find("hole")->bc_type, "velocity-inlet");
  EXPECT_THROW(ZoneTable::from_json("[{\"id\":0,\"name\":\"a\",\"bc_type\":\"wall\"},{\"id\":0,\"name\":\"b\",\"bc_type\":\"wall\"}]", "x.vdb"),
               BadInputError);
}

}  // namespace
}  // namespace lm
