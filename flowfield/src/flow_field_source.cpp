#include "storesep/flowfield/flow_field_source.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace storesep::flowfield {

FlowFieldAeroSource::FlowFieldAeroSource(std::shared_ptr<const FreeStreamModel> free_stream,
                                         std::shared_ptr<const InterferenceModel> interference,
                                         std::string label)
    : free_stream_(std::move(free_stream)),
      interference_(std::move(interference)),
      label_(std::move(label)) {
  if (!free_stream_) throw std::invalid_argument("flow-field aero source: no free-stream model");
}

FreeStreamSample FlowFieldAeroSource::FreeStream(const core::AeroQuery& q) const {
  return free_stream_->Evaluate(q.alpha_rad, q.beta_rad, q.mach);
}

InterferenceSample FlowFieldAeroSource::Interference(const core::AeroQuery& q) const {
  if (!interference_) return {};
  return interference_->Evaluate(StorePose::FromMatrix(q.p_cg_P_ft, q.R_BP), q.mach);
}

core::AeroSample FlowFieldAeroSource::Evaluate(const core::AeroQuery& q) const {
  const FreeStreamSample fs = FreeStream(q);
  const InterferenceSample in = Interference(q);
  core::AeroSample out;
  out.coefficients = fs.coefficients + in.coefficients;
  out.extrapolated = fs.extrapolated || in.extrapolated;
  return out;
}

std::string FlowFieldAeroSource::Describe() const {
  return fmt::format("flow-field model: free stream = {}; interference = {}",
                     free_stream_->Describe(),
                     interference_ ? interference_->Describe() : std::string("none"));
}

std::unique_ptr<FlowFieldAeroSource> MakeAnalyticAeroSource(const AnalyticFieldConfig& config,
                                                            const std::string& name) {
  auto free_stream = std::make_shared<FinnedStoreFreeStream>(config.free_stream);
  std::shared_ptr<const InterferenceModel> field;
  if (name != "none") field = MakeAnalyticField(config, name);
  return std::make_unique<FlowFieldAeroSource>(std::move(free_stream), std::move(field));
}

std::unique_ptr<core::AeroSource> MakeFlowFieldAeroSource(const FlowFieldSourceSpec& spec) {
  if (spec.kind == FlowFieldSourceSpec::Kind::kAnalytic) {
    if (spec.field_config.empty()) {
      throw std::invalid_argument(
          "flow-field source: an analytic field needs its config file (field_config)");
    }
    return MakeAnalyticAeroSource(LoadAnalyticFieldConfig(spec.field_config), spec.field);
  }
  if (spec.free_stream.empty()) {
    throw std::invalid_argument(
        "flow-field source: a tabulated model needs a free-air file (free_stream)");
  }
  const GridSet free_air = ReadGridSet(spec.free_stream, spec.grid_limit);
  auto table = std::make_shared<FreeStreamTable>(
      FreeStreamTable::FromFreeAir(free_air, spec.free_stream_options, spec.free_stream));
  std::shared_ptr<const InterferenceModel> interference;
  if (!spec.interference_grid.empty()) {
    GridSet grid = ReadGridSet(spec.interference_grid, spec.grid_limit);
    if (grid.metadata.free_air) {
      throw GridError(spec.interference_grid, 0, 0, "free_air",
                      "is a free-air set: an interference model needs grid data with the aircraft");
    }
    if (grid.metadata.content == GridContent::kCoefficients) {
      InterferenceReduction reduction = ComputeInterference(grid, *table);
      if (!reduction.extrapolated_rows.empty()) {
        // The free stream would be held there: the difference is not interference.
        const std::size_t row = reduction.extrapolated_rows.front();
        const GridPoint& p = grid.points[row - 1];
        throw GridError(
            spec.interference_grid, row, 0, "alpha_deg",
            fmt::format("alpha {:g} deg, beta {:g} deg, Mach {:g} lie outside the free-air "
                        "set '{}' ({} such rows): the interference cannot be reduced there",
                        p.alpha_deg, p.beta_deg, p.mach, spec.free_stream,
                        reduction.extrapolated_rows.size()));
      }
      grid = std::move(reduction.interference);
    }
    interference = std::make_shared<TabulatedInterference>(grid, spec.interference_options,
                                                           spec.interference_grid);
  }
  return std::make_unique<FlowFieldAeroSource>(std::move(table), std::move(interference));
}

}  // namespace storesep::flowfield
