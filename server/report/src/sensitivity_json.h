// Internal to report/: a metric's sensitivity as JSON (mc_json.cc writes
// it into per_variant[].sensitivity; names in mc_stats.h).
#pragma once

#include <nlohmann/json.hpp>

#include "servobench/server/engine/mc_sensitivity.h"

namespace servobench::server::internal {

[[nodiscard]] nlohmann::json SensitivityJson(const MetricSensitivity& metric);

}  // namespace servobench::server::internal
