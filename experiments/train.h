// `tailsafe train` and `tailsafe eval`.
#ifndef TAILSAFE_EXPERIMENTS_TRAIN_H_
#define TAILSAFE_EXPERIMENTS_TRAIN_H_

#include <string>
#include <vector>

namespace tailsafe::experiments {

int TrainCommand(const std::vector<std::string>& args);
int EvalCommand(const std::vector<std::string>& args);

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_TRAIN_H_
