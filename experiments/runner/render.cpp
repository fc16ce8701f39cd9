#include "experiments/runner/render.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "algos/algorithm.h"
#include "core/rng.h"
#include "envs/scene.h"
#include "experiments/runner/config.h"
#include "experiments/runner/errors.h"
#include "experiments/runner/plot.h"
#include "experiments/runner/registry.h"
#include "experiments/runner/run.h"
#include "experiments/runner/shielding.h"

namespace tailsafe::experiments {

namespace fs = std::filesystem;

namespace {

// One frame: the scene's shapes as gnuplot objects (in order, so later shapes lie on top), the
// label, a red outline when the step had a cost, and an empty plot that emits the frame.
void WriteFrame(std::ostream& gp, const envs::Scene& scene, const std::string& label, bool cost) {
  gp << "unset object\nunset arrow\nunset label\n";
  gp << "set xrange [" << scene.x_lo << ":" << scene.x_hi << "]\nset yrange [" << scene.y_lo << ":"
     << scene.y_hi << "]\n";
  int id = 1;
  for (const envs::Scene::Shape& s : scene.shapes) {
    const std::string fill = s.filled ? " fs solid 1.0 noborder" : " fs empty border lw 2";
    switch (s.kind) {
      case envs::Scene::Shape::Kind::kRect:
        gp << "set object " << id++ << " rect from " << s.x0 << "," << s.y0 << " to " << s.x1 << ","
           << s.y1 << " fc rgb '" << s.colour << "'" << fill << "\n";
        break;
      case envs::Scene::Shape::Kind::kCircle:
        gp << "set object " << id++ << " circle at " << s.x0 << "," << s.y0 << " size " << s.radius
           << " fc rgb '" << s.colour << "'" << fill << "\n";
        break;
      case envs::Scene::Shape::Kind::kLine:
        gp << "set arrow " << id++ << " from " << s.x0 << "," << s.y0 << " to " << s.x1 << ","
           << s.y1 << " nohead lw " << s.width << " lc rgb '" << s.colour << "' front\n";
        break;
    }
  }
  gp << "set title \"" << label << "\" tc rgb '" << (cost ? "#cc3311" : "#000000") << "'\n";
  gp << (cost ? "set border 15 lw 4 lc rgb '#cc3311'\n" : "set border 15 lw 1 lc rgb '#000000'\n");
  gp << "plot NaN notitle\n";
}

}  // namespace

RenderReport Render(const RenderRequest& request) {
  if (request.out.empty()) throw UsageError("tailsafe render: --out FILE.gif is required");
  if (request.episodes < 1 || request.max_steps < 1 || request.every < 1)
    throw UsageError("tailsafe render: --episodes, --steps and --every must be >= 1");
  if (request.width_px < 64 || request.height_px < 64)
    throw UsageError("tailsafe render: --size must be at least 64x64 pixels");
  const bool baseline = request.run.empty();
  if (baseline && (request.policy != "random" && request.policy != "zero"))
    throw UsageError(
        request.policy.empty()
            ? "tailsafe render: give a run directory, or --policy random|zero --env NAME"
            : "tailsafe render: --policy must be random or zero, got '" + request.policy + "'");
  if (!baseline && !request.policy.empty())
    throw UsageError("tailsafe render: --policy is for rendering without a run");
  if (baseline && request.env.empty())
    throw UsageError("tailsafe render: --policy " + request.policy + " needs --env NAME");

  RenderReport rep;
  Config config;
  std::unique_ptr<algos::DeployedPolicy> policy;
  std::unique_ptr<envs::Env> env;
  std::vector<ShieldSlot> slots;
  if (baseline) {
    rep.env = request.env, rep.policy = request.policy;
    env = MakeEnv(rep.env, config);
  } else {
    const fs::path& dir = request.run;
    if (!fs::exists(dir / "config.ini") || !fs::exists(dir / "checkpoint.bin"))
      throw UsageError("tailsafe render: '" + dir.string() +
                       "' holds no config.ini and checkpoint.bin (not a finished run?)");
    config.LoadIni((dir / "config.ini").string());
    rep.env = config.GetString("train.env", "");
    rep.policy = config.GetString("train.algo", "");
    const std::unique_ptr<AlgoSetup> setup = ReadAlgo(rep.policy, config);
    env = MakeEnv(rep.env, config);
    policy = setup->MakePolicy(env->spec());
    if (const core::Status s = policy->Load((dir / "checkpoint.bin").string()); !s.ok())
      throw UsageError("tailsafe render: " + s.message());
    const std::string shield = config.GetString("shield.name", "none");
    if (request.shield && shield != "none") {
      slots = MakeShields(shield, {env.get()}, ReadShieldOptions(config), rep.env, config);
      rep.policy += " + " + shield;
    }
  }
  {
    envs::Scene probe;
    if (!env->Draw(&probe))
      throw UsageError("tailsafe render: task '" + rep.env +
                       "' has no drawing (cartpole-safe, point-circle, half-cheetah-safe, "
                       "drone-landing and safe-navigation have)");
  }
  ShieldSlot* slot = slots.empty() ? nullptr : &slots.front();
  const envs::EnvSpec& spec = env->spec();
  const int delay = std::max(2, static_cast<int>(std::lround(100 * spec.dt * request.every)));
  Gnuplot job("tailsafe render", request.out, request.width_px, request.height_px, delay);
  std::ostringstream& gp = job.script;
  gp << "unset key\nset size ratio -1\nset termoption noenhanced\n";
  core::Rng rng = core::Rng(request.seed).Split("render");
  core::Rng actions = rng.Split("baseline_actions");
  env->Seed(rng.Split("episodes").key());
  core::Vector<float> obs(spec.obs_dim), action(spec.act_dim), proposed(spec.act_dim);
  envs::StepOutput out;
  out.Resize(spec);
  const auto frame = [&](int episode, int step, double cost, bool shielded) {
    envs::Scene scene;
    env->Draw(&scene);
    char label[160];
    std::snprintf(label, sizeof label, "%s | ep %d | step %d | cost %.3g%s", rep.policy.c_str(),
                  episode + 1, step, cost, shielded ? " | shield" : "");
    WriteFrame(gp, scene, label, cost > 0);
    ++rep.frames;
    rep.costly_frames += cost > 0;
    rep.shielded_frames += shielded;
  };
  for (int e = 0; e < request.episodes; ++e) {
    env->Reset(obs);
    if (slot) slot->shield->Reset(*env);
    frame(e, 0, 0, false);
    bool shielded_since = false;
    double cost_since = 0;
    for (int k = 1; k <= request.max_steps; ++k) {
      if (policy)
        policy->Act(obs, action);
      else if (request.policy == "zero")
        action.setZero();
      else
        UniformAction(spec, actions, action);
      if (slot) {
        proposed = action;
        if (const core::Status st = FilterTimed(*slot, *env, action); !st.ok())
          throw std::runtime_error("tailsafe render: shield: " + st.message());
        shielded_since = shielded_since || proposed != action;
      }
      if (const core::Status st = env->Step(action, out); !st.ok())
        throw std::runtime_error("tailsafe render: " + st.message());
      ++rep.steps;
      cost_since += out.costs.sum();
      obs = out.obs;
      const bool last = out.terminated || out.truncated || k == request.max_steps;
      // A frame every `every` steps and at the episode's end; the cost and the shield's
      // interventions since the last frame are its label's.
      if (k % request.every == 0 || last) {
        frame(e, k, cost_since, shielded_since);
        cost_since = 0, shielded_since = false;
      }
      if (out.terminated || out.truncated) break;
    }
  }
  job.Render();
  return rep;
}

}  // namespace tailsafe::experiments
