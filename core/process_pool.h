// Runs commands in worker processes, N at a time: the parallelism of valverl is across
// runs, each single-threaded (one intra-op thread is fastest on these tiny networks).
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace valverl {

struct Job {
  std::string id;                 // for progress and errors
  std::vector<std::string> argv;  // argv[0] is the program (a path)
  std::string log_path;           // stdout and stderr go here ("" = inherit)
  // If set, the forked worker calls this with argv[1..] and exits with its result instead of
  // exec'ing argv[0]: it starts with everything this process has loaded and initialised
  // (a valverl command run so skips LibTorch's start-up, ~0.6 s). Only for a process with
  // no threads of its own and no MPI: fork without exec copies neither.
  std::function<int(const std::vector<std::string>&)> run_in_child = {};
  // The id of a job of the same run_jobs() call that must have finished (whatever its exit
  // code) before this one starts ("" or an id not in the call: none). Meanwhile the workers
  // take the next jobs that can start.
  std::string after = {};
};

struct JobResult {
  std::string id;
  int exit_code = 0;  // 128 + signal if killed
  double wall_s = 0.0;
};

struct PoolCallbacks {
  std::function<void(const Job&)> started;
  std::function<void(const Job&, const JobResult&)> finished;
};

// Runs `jobs` with at most `workers` at once, each as soon as a worker is free and its
// `after` has finished, in job order otherwise; returns their results in job order.
// A failing job does not stop the others. The workers get OMP_NUM_THREADS=1 and
// OPENBLAS_NUM_THREADS=1 unless already set. SIGINT/SIGTERM to this process is forwarded to
// the workers, which are waited for before returning.
std::vector<JobResult> run_jobs(const std::vector<Job>& jobs, int workers,
                                const PoolCallbacks& callbacks = {});

// Whether SIGINT or SIGTERM reached the running (or the last) run_jobs(): its unstarted jobs
// report exit code 130, and so do the workers it stopped.
bool pool_interrupted();

// The path of the running executable (/proc/self/exe), for re-invoking valverl.
std::string self_executable();

}  // namespace valverl
