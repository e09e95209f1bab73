#include "study/sweep_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "agents/runtime.h"
#include "core/config.h"
#include "core/process_pool.h"

namespace fs = std::filesystem;

namespace valverl {
namespace {

std::string eta_text(double s) {
  if (!(s >= 0) || !std::isfinite(s)) return "?";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
  return buf;
}

bool has_checkpoint(const std::string& run_dir) {
  if (!fs::is_directory(run_dir)) return false;
  for (const auto& e : fs::directory_iterator(run_dir))
    if (e.path().filename().string().rfind("checkpoint", 0) == 0) return true;
  return false;
}

}  // namespace

std::set<std::string> sweep_groups(const Manifest& m, int task, int rank, int size) {
  std::set<std::string> mine;
  if (task >= 0) {
    if (task >= int(m.groups.size()))
      throw ConfigError("--task: value " + std::to_string(task) + " is out of range [0, " +
                        std::to_string(m.groups.size() - 1) + "]");
    mine.insert(m.groups[task]);
  } else {
    for (std::size_t g = 0; g < m.groups.size(); ++g)
      if (int(g % size) == rank) mine.insert(m.groups[g]);
  }
  return mine;
}

std::string slurm_script(const Manifest& m, const std::string& valverl,
                         const std::string& sweep_path,
                         const std::vector<std::string>& passthrough) {
  std::ostringstream out;
  out << "#!/bin/bash\n"
      << "# Slurm job array for sweep '" << m.name
      << "': one array task per group (a training run\n"
      << "# and its evaluations, or a controller's evaluations). Needs a filesystem shared by the "
         "nodes.\n"
      << "#SBATCH --job-name=valverl-" << m.name << "\n"
      << "#SBATCH --array=0-" << (m.groups.size() - 1) << "\n"
      << "#SBATCH --cpus-per-task=1\n"
      << "#SBATCH --output=" << m.dir << "/logs/slurm-%A_%a.out\n"
      << "export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1\n"
      << valverl << " sweep " << fs::absolute(sweep_path).string() << " --out " << m.dir;
  for (const auto& a : passthrough) out << " " << a;
  out << " --jobs 1 --task $SLURM_ARRAY_TASK_ID\n";
  return out.str();
}

SweepRunResult run_sweep_jobs(const Manifest& m, const SweepRunOptions& o) {
  if (!o.only.empty() && o.only != "train" && o.only != "eval")
    throw ConfigError("--only: value '" + o.only + "' is not one of {train, eval}");
  const std::string& exe = o.valverl;
  const std::string& who = o.who;
  const int workers = o.workers;
  std::map<std::string, const SweepJob*> by_id;
  for (const auto& j : m.jobs) by_id[j.id] = &j;
  int total = 0, done = 0, failed = 0, skipped = 0, already = 0, running = 0, interrupted = 0;
  // Training runs and evaluations take very different times: the ETA keeps them apart.
  std::map<std::string, double> busy_s;
  std::map<std::string, int> finished, pending;
  std::vector<std::string> failures;
  for (const auto& j : m.jobs)
    if (o.groups.count(j.group)) {
      ++total;
      if (!fs::exists(j.done)) ++pending[j.kind];
    }
  const auto t0 = std::chrono::steady_clock::now();
  auto progress = [&]() {
    double eta = 0.0;
    std::string unknown;
    for (const auto& [kind, n] : pending) {
      if (n <= 0) continue;
      if (finished[kind])
        eta += n * busy_s[kind] / finished[kind] / workers;
      else
        unknown += " + the " + kind + " jobs";
    }
    std::fprintf(stderr, "%s%d/%d done (%d earlier), %d running, %d failed, %d skipped, ETA %s%s\n",
                 who.c_str(), done + already, total, already, running, failed, skipped,
                 eta_text(eta).c_str(), unknown.c_str());
  };

  // Phase 1 trains, phase 2 evaluates what trained.
  const std::string& only = o.only;
  for (const char* phase : {"train", "eval"}) {
    if (!only.empty() && only != phase) {
      // Not run now, but what it finished earlier still counts towards the total.
      for (const auto& j : m.jobs)
        already += j.kind == phase && o.groups.count(j.group) && fs::exists(j.done);
      continue;
    }
    std::vector<Job> jobs;
    std::vector<const SweepJob*> chosen;
    // batch_seeds: a batch's pending train jobs, run as one process (its Job's id is the
    // batch's), in manifest order.
    std::map<std::string, std::vector<const SweepJob*>> batches;
    for (const auto& j : m.jobs) {
      if (j.kind != phase || !o.groups.count(j.group)) continue;
      if (fs::exists(j.done)) {
        ++already;
        continue;
      }
      if (!j.after.empty() && !fs::exists(by_id.at(j.after)->done)) {
        ++skipped;  // its training failed
        --pending[j.kind];
        continue;
      }
      if (!j.batch.empty()) {
        batches[j.batch].push_back(&j);
        continue;
      }
      Job job{j.id, {exe}, j.log};
      job.argv.insert(job.argv.end(), j.args.begin(), j.args.end());
      job.after = j.wait_for;
      if (j.kind == "train" && has_checkpoint(j.args[5])) job.argv.push_back("--resume");
      // An evaluation takes a fraction of a second; starting valverl (LibTorch) takes 0.6 s.
      // So it runs in a fork of this process, which has loaded everything already. Training
      // keeps its own exec'd process (a fresh address space for hours of work).
      const bool fork_eval = j.kind == "eval" && o.run_evaluation;
      if (fork_eval) use_single_thread();  // no BLAS or OpenMP worker threads to fork
      if (fork_eval) job.run_in_child = o.run_evaluation;
      jobs.push_back(job);
      chosen.push_back(&j);
    }
    // Longest first, so that the short ones fill the workers at the end instead of a long one
    // running alone (longest-processing-time scheduling: the last job to start is the
    // shortest): training runs by their estimated work (SweepJob::cost), then the evaluations
    // that need no training (controllers: the oracle's take seconds where a policy's take a
    // fraction of one) before the others. Each job is independent: the order moves no number.
    {
      std::vector<std::size_t> order(jobs.size());
      for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
      std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) {
        if (chosen[x]->cost != chosen[y]->cost) return chosen[x]->cost > chosen[y]->cost;
        return chosen[x]->after.empty() > chosen[y]->after.empty();
      });
      std::vector<Job> sorted_jobs;
      std::vector<const SweepJob*> sorted_chosen;
      for (std::size_t i : order) {
        sorted_jobs.push_back(jobs[i]);
        sorted_chosen.push_back(chosen[i]);
      }
      jobs = std::move(sorted_jobs);
      chosen = std::move(sorted_chosen);
    }
    for (const auto& [batch, members] : batches) {
      const SweepJob& first = *members.front();
      std::string seeds;
      bool resume = false;
      for (const SweepJob* j : members) {
        seeds += (seeds.empty() ? "" : ",") + j->tags["seed"].dump();
        resume = resume || has_checkpoint(j->args[5]);
      }
      Job job{batch, {exe}, m.dir + "/logs/" + batch + "__seeds.log"};
      for (const auto& a : first.batch_args) job.argv.push_back(a == "{seeds}" ? seeds : a);
      if (resume) job.argv.push_back("--resume");
      jobs.push_back(job);
    }
    // A batch's members are done when their run finished (policy.pt), whatever the others did.
    auto finish_batch = [&](const Job& job, const JobResult& res) {
      for (const SweepJob* j : batches.at(job.id)) {
        busy_s[j->kind] += res.wall_s / batches.at(job.id).size();
        ++finished[j->kind];
        --pending[j->kind];
        if (fs::exists(j->args[5] + "/policy.pt")) {
          ++done;
          std::ofstream(j->done) << "done\n";
        } else if (pool_interrupted() && res.exit_code == 130) {
          ++interrupted;
        } else {
          ++failed;
          failures.push_back(j->id + " (batch exit " + std::to_string(res.exit_code) + ", log " +
                             job.log_path + ")");
          std::fprintf(stderr, "%sFAILED %s: batch exit %d, see %s\n", who.c_str(), j->id.c_str(),
                       res.exit_code, job.log_path.c_str());
        }
      }
      progress();
    };
    PoolCallbacks cb;
    cb.started = [&](const Job&) { ++running; };
    cb.finished = [&](const Job& job, const JobResult& res) {
      --running;
      if (batches.count(job.id)) return finish_batch(job, res);
      const std::string& kind = by_id.at(job.id)->kind;
      busy_s[kind] += res.wall_s;
      ++finished[kind];
      --pending[kind];
      if (res.exit_code == 0) {
        ++done;
        if (by_id.at(job.id)->kind == "train") std::ofstream(by_id.at(job.id)->done) << "done\n";
      } else if (pool_interrupted() && res.exit_code == 130) {
        ++interrupted;  // stopped by the user's Ctrl-C: resumable, not a failure
        return;
      } else {
        ++failed;
        failures.push_back(job.id + " (exit " + std::to_string(res.exit_code) + ", log " +
                           job.log_path + ")");
        std::fprintf(stderr, "%sFAILED %s: exit %d, see %s\n", who.c_str(), job.id.c_str(),
                     res.exit_code, job.log_path.c_str());
      }
      progress();
    };
    run_jobs(jobs, workers, cb);
    // Interrupted: stop here, rather than start the next phase's jobs.
    if (pool_interrupted()) break;
  }
  SweepRunResult out;
  out.total = total;
  out.done = done;
  out.already = already;
  out.failed = failed;
  out.skipped = skipped;
  out.interrupted = interrupted;
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out.failures = failures;
  return out;
}

}  // namespace valverl
