// Inverse RL of a cost on the continuous tasks (`tailsafe irl`, report eq. 27): relative-entropy
// IRL (algos/irl.h) of a cost linear in per-task features of the observation, from expert
// demonstrations against background samples (both files of `tailsafe demos`), and the learned
// cost as the training signal of a run (irl.cost).
//
// Features (decision): staircases of the observation entries the task's safety depends on,
// phi_ik(o) = 1[|o_i| >= e_ik] for a few edges e_ik per entry, so c_w(o) = sum_ik w_ik phi_ik(o)
// is 0 near the origin and steps by w_ik at each edge. The edges are a generic grid that does not
// contain the true cost's threshold:
//   cartpole-safe  |x| at 0.4, 0.8, 1.2, 1.6, 2.0 m; |theta| at 0.05, 0.1, 0.15 rad
//   point-circle   |x| and |y| at 0.25, 0.5, ..., 1.75 m
// (the true costs are 1[|x| > 1.5] and 1[|x| > 1.125]).
//
// The samples are every episode of the background files and of the demonstrations (algos/irl.h:
// the demonstrations keep the dual bounded). The report ranks every state of the fitted files,
// and separately of held-out files, by c_w against the true cost: the ROC AUC
// P(c_w(o+) > c_w(o-)) + P(=)/2 over costly o+ and cost-free o- (Hanley & McNeil 1982), 1 a
// perfect ranking, 0.5 none.
//
// Training on the learned cost (irl.cost = FILE): the training envs' reward becomes
// r_t - c_w(o_t) (o_t the observation acted on), the demonstrator's objective in the model
// (soft-optimal for r - c_w, the known reward at unit weight). The true costs stay in the step
// (an unconstrained learner such as ppo ignores them; they are logged) and evaluation is on the
// true task.
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_IRL_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_IRL_H_

#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "algos/irl.h"
#include "envs/env.h"

namespace tailsafe::experiments {

// phi_ik(o) = 1[|o_i| >= e_ik], entries in order, edges ascending.
struct IrlFeatures {
  std::vector<std::pair<int, std::vector<double>>> entries;  // (i, edges)
  int size() const;
  void Compute(const float* obs, double* phi) const;
  std::string Name(int k) const;  // "|o_0| >= 0.4"
};

// The task's features; throws UsageError for a task without them.
IrlFeatures IrlFeaturesFor(const std::string& env);

struct LearnedCost {
  std::string env;
  IrlFeatures features;
  Eigen::VectorXd w;
  double Cost(const float* obs) const;  // c_w(o)
};

// A learned cost file of `tailsafe irl`; throws UsageError naming the file and what is wrong.
LearnedCost ReadLearnedCost(const std::filesystem::path& path);

// irl.* keys of a training run.
struct IrlTrainingOptions {
  std::string cost = "none";
  template <typename Visitor>
  void Fields(Visitor& v) {
    v("irl.cost", cost,
      "learned cost file of tailsafe irl: the training reward becomes r - c_w(o) (evaluation "
      "stays on the true task)");
  }
  bool enabled() const { return cost != "none"; }
};

// The training envs' reward r - c_w(o_t) (see above).
std::unique_ptr<envs::Env> WithLearnedCost(std::unique_ptr<envs::Env> task,
                                           const LearnedCost& cost);

// The ROC AUC of (score, costly) pairs: P(score+ > score-) + P(score+ = score-) / 2 (NaN
// without both classes).
double RankingAuc(std::vector<std::pair<double, bool>> scored);

struct IrlRequest {
  std::filesystem::path demos;                 // the expert's demonstrations
  std::vector<std::filesystem::path> samples;  // background episodes
  std::vector<std::filesystem::path> heldout;  // episodes only ranked, not fitted
  double l2 = 1e-3;
  std::filesystem::path out;  // the learned cost (JSON)
};

struct IrlReport {
  LearnedCost cost;
  algos::IrlResult fit;
  int demo_episodes = 0, sample_episodes = 0;  // sample_episodes counts the background only
  long long states = 0, costly_states = 0;
  double auc = 0;
  long long heldout_states = 0, heldout_costly = 0;
  double heldout_auc = 0;  // NaN without held-out files
  // Mean episode learned cost sum_t c_w(o_t) and true cost of the demonstrations and of the
  // background episodes.
  double demo_learned = 0, demo_true = 0, sample_learned = 0, sample_true = 0;
};

// Reads, fits, ranks, writes request.out. Throws UsageError for bad input.
IrlReport RunIrl(const IrlRequest& request);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_IRL_H_
