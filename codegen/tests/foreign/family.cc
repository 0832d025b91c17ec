#include "family.h"

#include <memory>

#include "foreign_gat_exporter.h"
#include "foreign_gat_heads_keys.h"
#include "foreign_gat_heads_where.h"
#include "foreign_gat_keepdim.h"
#include "foreign_mlp_layernorm.h"
#include "foreign_transformer.h"

namespace i2x::foreign {
namespace {

// One object and one workspace per member, made and init()ed once (outside any cycle).
template <class M>
struct Instance {
  M model;
  typename M::Workspace workspace;
  Instance() { model.init({}, workspace.bytes); }
};

template <class M>
void run_member(const float* x, const float* mask, float* y) {
  static const std::unique_ptr<Instance<M>> instance = std::make_unique<Instance<M>>();
  typename M::Inputs in{.x = x};
  if constexpr (requires { in.mask; }) in.mask = mask;
  instance->model.run(in, {.y = y}, instance->workspace.bytes);
}

template <class M>
constexpr std::size_t mask_elements() {
  if constexpr (requires { M::k_mask_elements; }) {
    return M::k_mask_elements;
  } else {
    return 0;
  }
}

template <class M>
Member member(const char* name) {
  return {name, M::k_x_elements, mask_elements<M>(), M::k_y_elements, &run_member<M>};
}

}  // namespace

const std::vector<Member>& family() {
  static const std::vector<Member> members = {
      member<gat_exporter::Model>("gat_exporter"),
      member<gat_heads_keys::Model>("gat_heads_keys"),
      member<gat_heads_where::Model>("gat_heads_where"),
      member<gat_keepdim::Model>("gat_keepdim"),
      member<transformer::Model>("transformer"),
      member<mlp_layernorm::Model>("mlp_layernorm"),
  };
  return members;
}

}  // namespace i2x::foreign
