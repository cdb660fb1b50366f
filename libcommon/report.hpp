// report.hpp — the JSON report a tool writes with --report (and that Make
// pipelines collect). It is plain nlohmann::json: tools add fields freely, but
// keep names snake_case and units in the name (seconds, bytes, voxels).
#pragma once

#include <nlohmann/json.hpp>

namespace lm {
using Report = nlohmann::ordered_json;
}
