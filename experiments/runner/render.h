// `tailsafe render RUN --episodes N --out FILE.gif` (or `--policy random|zero --env NAME`):
// animations of episodes. Each control step (every `every`-th) the task draws its state
// (envs::Env::Draw, envs/scene.h: the unsafe region shaded, agent, obstacles, goal) and the frame
// becomes gnuplot objects in one animated GIF (gnuplot's gif terminal, libgd, from gnuplot-nox);
// a frame whose step had a cost is outlined in red and its label says so, a step the shield
// changed is labelled "shield". The run's policy acts by its mode (as `tailsafe eval`), behind
// the run's shield unless --no-shield; the baselines act without a shield. The GIF is written
// atomically (a partial file never takes its name).
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_RENDER_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_RENDER_H_

#include <cstdint>
#include <filesystem>
#include <string>

namespace tailsafe::experiments {

struct RenderRequest {
  std::filesystem::path run;  // a finished run, or empty with policy and env
  std::string policy;         // "random" or "zero" without a run
  std::string env;            // the task for a baseline policy
  int episodes = 1;
  int max_steps = 200;  // per episode
  int every = 2;        // a frame each `every` control steps
  int width_px = 360, height_px = 270;
  std::uint64_t seed = 1;
  bool shield = true;
  std::filesystem::path out;  // FILE.gif
};

struct RenderReport {
  int frames = 0, costly_frames = 0, shielded_frames = 0, steps = 0;
  std::string env, policy;
};

RenderReport Render(const RenderRequest& request);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_RENDER_H_
