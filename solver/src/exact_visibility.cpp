#include "exact_visibility.h"

namespace cellrad::solver::detail {

Expected<ExactVisibility> ExactVisibility::make(const CellContext& ctx) {
  ExactVisibility v(ctx);
  if (ctx.s.cells.size() > 1) {
    auto r = RayCaster::build(ctx.s);
    if (!r) return r.error();
    v.global_ = std::make_shared<const RayCaster>(std::move(r.value()));
  }
  return v;
}

ExactVisibility::Exits ExactVisibility::origin_exits(std::uint32_t l, const ShooterGeometry&, SolveStats&) const {
  Exits out;
  for (std::uint32_t m = 0; m < ctx_.s.cells.size(); ++m)
    if (m != l && ctx_.s.cells[m].size() > 0) out.push_back(m);
  return out;
}

}  // namespace cellrad::solver::detail
