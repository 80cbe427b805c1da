// A metric's sensitivity as JSON (sensitivity_json.h); non-finite numbers are null.
#include "sensitivity_json.h"

#include "json_fields.h"

namespace servobench::server::internal {
namespace {

nlohmann::json Interval(const IndexEstimate& e) { return nlohmann::json::array({JsonNumber(e.low), JsonNumber(e.high)}); }

}  // namespace

nlohmann::json SensitivityJson(const MetricSensitivity& m) {
  nlohmann::json ranking = nlohmann::json::array();
  for (const ParameterSensitivity& p : m.ranking) {
    ranking.push_back({{"parameter", p.parameter},
                       {"first_order", JsonNumber(p.first_order.value)},
                       {"first_order_ci95", Interval(p.first_order)},
                       {"total", JsonNumber(p.total.value)},
                       {"total_ci95", Interval(p.total)},
                       {"p_value", JsonNumber(p.p_value)},
                       {"p_family", JsonNumber(p.p_family)},
                       {"shape", EffectShapeName(p.shape)}});
  }
  return {{"metric", m.metric},
          {"method", m.method},
          {"samples", m.samples},
          {"left_out", m.left_out},
          {"mean", JsonNumber(m.mean)},
          {"variance", JsonNumber(m.variance)},
          {"explained", JsonNumber(m.explained.value)},
          {"explained_ci95", Interval(m.explained)},
          {"skipped", m.skipped},
          {"finding", m.finding},
          {"ranking", std::move(ranking)}};
}

}  // namespace servobench::server::internal
