// Learning curves of a directory of runs, grouped by valve and label (guide_comparison.h's
// GuidedRun): per-episode mean and 95 % bootstrap CI of the training cost (the paper's
// Fig. 5) and of the evaluation MSE, the final evaluation MSE over seeds, the episodes each
// group needs to first reach an evaluation MSE (default: the guide's, from `guide` runs of
// the same valve; the median over the seeds that reach it, as `valverl stats` gives it), and,
// against each run's guide on its own references, the safety ratio (worst eval MSE / guide's), the
// training episodes costing more than the guide, and the cumulative training cost to episodes 50,
// 100, 500, 2500. A group pools the seeds of one set of the protocol (study/protocol.h) and
// says which ("seed_set", "seed_list"), as the rows of `valverl stats` do.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "study/protocol.h"

namespace valverl {

struct CurvesOptions {
  std::optional<double> target_mse;  // the evaluation MSE to reach; default the guide runs'
  int smooth = 20;                   // moving-average window of the training cost [episodes]
  double bound = 1.2;  // runs whose worst eval MSE exceeds bound x the guide's are counted
  SeedProtocol protocol;
};

// One object per (valve, label, seed set), in that order. Throws ConfigError if `dir` is not a
// directory or holds no run.h5; a run.h5 it cannot read is skipped with a line on stderr.
nlohmann::json learning_curves(const std::string& dir, const CurvesOptions& o = {});

}  // namespace valverl
