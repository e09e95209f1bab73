// Running a sweep's manifest (sweep.h): its training jobs, then the evaluations of what
// trained, in worker processes (core/process_pool.h), skipping what is done, resuming what
// checkpointed, and keeping a failure to its own job.
#pragma once

#include <functional>
#include <set>
#include <string>
#include <vector>

#include "study/sweep.h"

namespace valverl {

struct SweepRunOptions {
  int workers = 1;
  std::string only;              // "" (both phases), "train" or "eval"
  std::set<std::string> groups;  // the manifest's groups this process runs
  std::string valverl;           // the binary each job runs
  // Runs `valverl args` (an evaluation) in a fork of this process, which has loaded LibTorch
  // already, instead of a fresh one; empty: every job is a fresh process.
  std::function<int(const std::vector<std::string>& args)> run_evaluation;
  std::string who = "[sweep] ";  // the progress lines' prefix
};

struct SweepRunResult {
  int total = 0;        // jobs of the chosen groups
  int done = 0;         // finished now
  int already = 0;      // done before this run
  int failed = 0;       // non-zero exit (a failed training run's evaluations are skipped)
  int skipped = 0;      // evaluations of a run that did not train
  int interrupted = 0;  // stopped by SIGINT or SIGTERM: the same command resumes them
  double wall_s = 0.0;
  std::vector<std::string> failures;  // "id (exit N, log FILE)"
};

// Runs the jobs of `o.groups` of `m`, with progress on stderr. Throws ConfigError for a bad
// `o.only`.
SweepRunResult run_sweep_jobs(const Manifest& m, const SweepRunOptions& o);

// The groups of process `rank` of `size` (every size-th), or group `task` alone (task >= 0, a
// Slurm array task). Throws ConfigError for a task out of range.
std::set<std::string> sweep_groups(const Manifest& m, int task, int rank, int size);

// A Slurm job-array script with one array task per group of `m`, each running
// `valverl sweep SWEEP --out DIR <passthrough> --jobs 1 --task K`.
std::string slurm_script(const Manifest& m, const std::string& valverl,
                         const std::string& sweep_path,
                         const std::vector<std::string>& passthrough);

}  // namespace valverl
