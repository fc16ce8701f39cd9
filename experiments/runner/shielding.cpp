#include "experiments/runner/shielding.h"

#include <chrono>
#include <stdexcept>

#include "experiments/runner/errors.h"
#include "experiments/runner/options.h"
#include "experiments/runner/registry.h"

namespace tailsafe::experiments {

shields::ShieldOptions ReadShieldOptions(Config& c) {
  shields::ShieldOptions o;
  ReadFields(c, "shield.", o);
  if (const core::Status s = o.Validate(); !s.ok()) throw UsageError(s.message());
  return o;
}

std::vector<ShieldSlot> MakeShields(const std::string& name,
                                    const std::vector<const envs::Env*>& envs,
                                    const shields::ShieldOptions& options,
                                    const std::string& env_name, Config& config) {
  std::vector<ShieldSlot> slots;
  if (name == "none") return slots;
  for (const envs::Env* env : envs) {
    ShieldSlot slot;
    slot.explore = MakeEnv(env_name, config);
    auto made = shields::MakeShield(name, *env, options, slot.explore.get());
    if (!made.ok()) throw UsageError("option 'shield.name': " + made.status().message());
    slot.shield = std::move(made.value());
    slot.proposed = core::Vector<float>::Zero(env->spec().act_dim);
    slots.push_back(std::move(slot));
  }
  return slots;
}

core::Status FilterTimed(ShieldSlot& slot, const envs::Env& env, core::VectorRef<float> action) {
  slot.proposed = action;
  shields::ShieldOutcome outcome;
  const auto t0 = std::chrono::steady_clock::now();
  const core::Status st = slot.shield->Filter(env, slot.proposed, action, &outcome);
  const double us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  if (st.ok()) slot.stats.Add(outcome, us);
  return st;
}

algos::ActionFn Shielded(algos::ActionFn act, ShieldSlot* slot, const envs::Env& env) {
  if (slot == nullptr) return act;
  return [act = std::move(act), slot, &env](const core::Vector<float>& o, core::Vector<float>& a) {
    act(o, a);
    if (const core::Status st = FilterTimed(*slot, env, a); !st.ok())
      throw std::runtime_error("shield: " + st.message());
  };
}

}  // namespace tailsafe::experiments
