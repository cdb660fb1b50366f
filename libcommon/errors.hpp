// errors.hpp — the exit-code table shared by every levelmesh tool, and the typed
// exceptions that libraries throw. Only a tool's main() catches them (see
// libcommon/tool.hpp), so a library never prints, exits or aborts.
//
// Contract: every message is one line that names what was wrong with what, and
// says how to fix it, e.g.
//   "part.stl: binary STL says 1200 triangles but the file holds 1187; re-export it"
#pragma once

#include <stdexcept>
#include <string>

namespace lm {

// One table for all tools (DESIGN.md, "The tool contract").
enum class ExitCode : int {
  Success = 0,        // ran and every requested check passed
  CheckFailed = 1,    // ran, valid output written, but a requested check failed
  Usage = 2,          // bad command line
  BadInput = 3,       // unreadable or invalid input; no output written
  ResourceLimit = 4,  // memory, cell budget or similar limit reached
  Internal = 5,       // a bug in levelmesh: please report it
};

// Text of the table, for --help epilogues.
const char* exit_code_table();

class Error : public std::runtime_error {
 public:
  Error(ExitCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ExitCode code() const noexcept { return code_; }

 private:
  ExitCode code_;
};

// A bad command line: unknown option, missing value, inconsistent options.
class UsageError : public Error {
 public:
  explicit UsageError(const std::string& m) : Error(ExitCode::Usage, m) {}
};

// Input that cannot be read or is not valid: empty, truncated, not finite,
// indices out of range, wrong format. No output is written.
class BadInputError : public Error {
 public:
  explicit BadInputError(const std::string& m) : Error(ExitCode::BadInput, m) {}
};

// A resource limit was hit (memory, cell budget, disk).
class ResourceError : public Error {
 public:
  explicit ResourceError(const std::string& m) : Error(ExitCode::ResourceLimit, m) {}
};

// An invariant of levelmesh itself failed.
class InternalError : public Error {
 public:
  explicit InternalError(const std::string& m) : Error(ExitCode::Internal, m) {}
};

}  // namespace lm
