#include "libcommon/provenance.hpp"

#include <nlohmann/json.hpp>

#include "libcommon/errors.hpp"
#include "libcommon/sha256.hpp"

namespace lm {

namespace {
// The name an input is recorded under ("-" for stdin).
std::string input_name(const std::string& path) { return path.empty() ? std::string("-") : path; }
}  // namespace

void Provenance::add_input(const std::string& path, std::string_view bytes) {
  inputs.push_back({input_name(path), sha256_hex(bytes.data(), bytes.size())});
}

void Provenance::add_input_digest(const std::string& path, const std::string& sha256_hex) {
  inputs.push_back({input_name(path), sha256_hex});
}

void Provenance::add_input_while(const std::string& path, std::string_view bytes,
                                 const std::function<void()>& work) {
  // BYTES outlive the hasher (which joins on every exit), so they are lent.
  BackgroundSha256 hasher;
  hasher.add_borrowed(bytes.data(), bytes.size());
  work();
  inputs.push_back({input_name(path), hasher.finish_hex()});
}

std::string Provenance::to_json() const {
  nlohmann::json j;
  j["tool"] = tool;
  j["version"] = version;
  j["command_line"] = command_line;
  j["inputs"] = nlohmann::json::array();
  for (const auto& in : inputs) j["inputs"].push_back({{"path", in.path}, {"sha256", in.sha256}});
  j["history"] = nlohmann::json::array();
  for (const auto& h : history) j["history"].push_back(nlohmann::json::parse(h, nullptr, false));
  return j.dump();
}

Provenance Provenance::from_json(const std::string& text) {
  const auto j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    throw BadInputError("provenance record is not valid JSON; the file was not written by levelmesh");
  Provenance p;
  try {
    p.tool = j.at("tool").get<std::string>();
    p.version = j.at("version").get<std::string>();
    p.command_line = j.at("command_line").get<std::string>();
    for (const auto& in : j.at("inputs"))
      p.inputs.push_back({in.at("path").get<std::string>(), in.at("sha256").get<std::string>()});
    if (j.contains("history"))
      for (const auto& h : j["history"]) p.history.push_back(h.dump());
  } catch (const nlohmann::json::exception& e) {
    throw BadInputError(std::string("provenance record is incomplete (") + e.what() +
                        "); the file was not written by levelmesh");
  }
  return p;
}

std::string join_command_line(int argc, const char* const* argv) {
  std::string line;
  for (int i = 0; i < argc; ++i) {
    const std::string arg = argv[i];
    if (i) line += ' ';
    const bool plain = !arg.empty() && arg.find_first_of(" \t\n'\"\\$`*?;&|<>()[]{}!#~") == std::string::npos;
    if (plain) {
      line += arg;
      continue;
    }
    line += '\'';
    for (char c : arg) line += (c == '\'') ? std::string("'\\''") : std::string(1, c);
    line += '\'';
  }
  return line;
}

}  // namespace lm
