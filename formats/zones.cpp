#include "formats/zones.hpp"

#include <cctype>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "libcommon/errors.hpp"

namespace lm {

const std::vector<std::string>& fluent_bc_types() {
  static const std::vector<std::string> types = {
      "wall",           "velocity-inlet",  "pressure-inlet",     "mass-flow-inlet",
      "pressure-outlet", "outflow",        "pressure-far-field", "symmetry",
      "periodic",       "axis",            "interface",          "inlet-vent",
      "outlet-vent",    "intake-fan",      "exhaust-fan",        "interior"};
  return types;
}

bool is_safe_zone_name(const std::string& name) {
  if (name.empty()) return false;
  return std::all_of(name.begin(), name.end(), [](unsigned char c) {
    return std::isalnum(c) || c == '_' || c == '.' || c == ':' || c == '-';
  });
}

std::int32_t ZoneTable::add(const std::string& name, const std::string& bc_type) {
  const std::string type = bc_type.empty() ? "wall" : bc_type;
  if (const Zone* z = find(name)) {
    if (!bc_type.empty() && z->bc_type != type)
      throw UsageError("zone '" + name + "' is given two boundary types ('" + z->bc_type +
                       "' and '" + type + "'); give each zone one type");
    return z->id;
  }
  Zone z;
  z.id = static_cast<std::int32_t>(zones_.size());
  z.name = name;
  z.bc_type = type;
  zones_.push_back(z);
  return z.id;
}

const Zone* ZoneTable::find(std::int32_t id) const {
  for (const auto& z : zones_)
    if (z.id == id) return &z;
  return nullptr;
}

const Zone* ZoneTable::find(const std::string& name) const {
  for (const auto& z : zones_)
    if (z.name == name) return &z;
  return nullptr;
}

std::string ZoneTable::to_json() const {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& z : zones_) j.push_back({{"id", z.id}, {"name", z.name}, {"bc_type", z.bc_type}});
  return j.dump();
}

ZoneTable ZoneTable::from_json(const std::string& text, const std::string& source) {
  const auto j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_array())
    throw BadInputError(source + ": zone table is not a JSON array; the file was not written by levelmesh");
  ZoneTable table;
  for (const auto& e : j) {
    Zone z;
    try {
      z.id = e.at("id").get<std::int32_t>();
      z.name = e.at("name").get<std::string>();
      z.bc_type = e.at("bc_type").get<std::string>();
    } catch (const nlohmann::json::exception&) {
      throw BadInputError(source + ": zone table entry lacks id, name or bc_type; rewrite the file with levelmesh");
    }
    if (table.find(z.id) || table.find(z.name))
      throw BadInputError(source + ": zone table repeats zone '" + z.name + "'; rewrite the file with levelmesh");
    table.zones_.push_back(z);
  }
  return table;
}

SurfaceSpec parse_surface_spec(const std::string& spec) {
  SurfaceSpec s;
  // Split at the last two colons that are followed by a valid zone/bc word, so
  // paths containing ':' still work when no zone is given.
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const auto colon = spec.find(':', start);
    if (colon == std::string::npos) {
      parts.push_back(spec.substr(start));
      break;
    }
    parts.push_back(spec.substr(start, colon - start));
    start = colon + 1;
  }
  s.path = parts[0];
  if (parts.size() >= 2) s.zone = parts[1];
  if (parts.size() >= 3) s.bc_type = parts[2];
  if (parts.size() > 3)
    throw UsageError("surface '" + spec + "' has too many ':' parts; write PATH[:ZONE[:BCTYPE]]");
  if (s.path.empty()) throw UsageError("surface '" + spec + "' has no path; write PATH[:ZONE[:BCTYPE]]");
  if (parts.size() >= 2 && !is_safe_zone_name(s.zone))
    throw UsageError("zone name '" + s.zone + "' in '" + spec +
                     "' must be non-empty and use only letters, digits and _ . : -");
  if (!s.bc_type.empty()) {
    const auto& types = fluent_bc_types();
    if (std::find(types.begin(), types.end(), s.bc_type) == types.end())
      throw UsageError("boundary type '" + s.bc_type + "' in '" + spec +
                       "' is not a FLUENT type; use e.g. wall, velocity-inlet, pressure-outlet, symmetry");
  }
  return s;
}

std::string sanitized_zone_name(const std::string& name) {
  std::string s = name;
  for (char& c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '-')) c = '_';
  return s;
}

std::string zone_name_from_path(const std::string& path) {
  if (path.empty() || path == "-") return "wall";
  std::string stem = path.substr(path.find_last_of('/') + 1);
  for (const char* ext : {".gz", ".stl", ".STL", ".obj", ".OBJ", ".vdb"}) {
    const std::string e = ext;
    if (stem.size() > e.size() && stem.compare(stem.size() - e.size(), e.size(), e) == 0)
      stem.resize(stem.size() - e.size());
  }
  return stem.empty() ? std::string("wall") : sanitized_zone_name(stem);
}

}  // namespace lm
