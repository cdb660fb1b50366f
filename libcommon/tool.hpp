// tool.hpp — the command-line contract every levelmesh tool follows (DESIGN.md).
//
// A tool's main() builds one Tool, declares each option once (name, type,
// default, unit, help), and hands its work to run(). run() then provides:
//   --help        usage generated from the declarations, on stdout, exit 0
//   --version     tool, levelmesh, library and format versions, exit 0
//   -q / -v       quiet / verbose messages on stderr
//   --report F    a JSON report (what the work put in ctx.report, plus exit
//                 code, error text and wall time), written atomically, also on failure
//   --help-table  the option table as Markdown, for the tool's README
//   --name=value  works for every option, so Make variables drop straight in
// and maps every lm::Error to its exit code with a one-line message; nothing
// else catches them. CLI11 stays inside tool.cpp: mains include only this.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "libcommon/provenance.hpp"
#include "libcommon/report.hpp"

namespace lm {

// What the work of a tool receives from run().
struct RunContext {
  std::string tool;          // tool name
  std::string command_line;  // the whole argv, shell-quoted
  Report& report;            // fields for --report; the work adds its own
  bool quiet = false;
  bool verbose = false;
};

// The provenance of this run's outputs: tool, levelmesh version and command
// line; the work adds its inputs (and their history).
Provenance run_provenance(const RunContext& ctx);

class Tool {
 public:
  // name: "stl2sdf"; summary: one line; usage: "stl2sdf [OPTIONS] SURFACE... [-o OUT.vdb]";
  // description: a paragraph or two shown by --help after the usage line.
  Tool(std::string name, std::string summary, std::string usage, std::string description);
  ~Tool();
  Tool(const Tool&) = delete;
  Tool& operator=(const Tool&) = delete;

  // Each option is declared once. names: CLI11 style ("-o,--output", "--voxel").
  // The variable's value at declaration is the default shown in --help.
  // unit: printed in --help, e.g. "world units", "voxels" (empty: none).
  void option(const std::string& names, double& value, const std::string& help,
              const std::string& unit = "");
  void option(const std::string& names, int& value, const std::string& help,
              const std::string& unit = "");
  void option(const std::string& names, std::string& value, const std::string& help,
              const std::string& unit = "");
  // Repeatable option (each use appends one value).
  void option(const std::string& names, std::vector<std::string>& values, const std::string& help);
  // Ordered options: each use appends {long name without "--", value} to EVENTS
  // in command-line order, so options bound to one EVENTS vector keep their
  // interleaving (sdfedit's "--subtract A --offset 1 --union B" is a sequence).
  // VALUE_KIND names the value in --help ("tool spec", "world units"); empty
  // makes the option a flag whose value is "".
  using OrderedEvents = std::vector<std::pair<std::string, std::string>>;
  void ordered(const std::string& names, OrderedEvents& events, const std::string& value_kind,
               const std::string& help);
  // A string option restricted to a set of choices.
  void choice(const std::string& names, std::string& value, const std::vector<std::string>& choices,
              const std::string& help);
  void flag(const std::string& names, bool& value, const std::string& help);
  // Positional arguments (all remaining words). min: how many are required.
  void positionals(const std::string& name, std::vector<std::string>& values,
                   const std::string& help, int min = 0);

  // Extra lines for --version (library and format versions the tool uses).
  void add_version_text(const std::string& text);
  // Extra paragraph printed at the end of --help (examples).
  void add_epilogue(const std::string& text);

  // Parses argv, runs work(ctx), maps errors to exit codes. Returns the exit code
  // for main() to return. work may return ExitCode::CheckFailed (as int 1) after
  // writing valid output, or 0.
  int run(int argc, char** argv, const std::function<int(RunContext&)>& work);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lm
