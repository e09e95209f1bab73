// valverl sweep: a grid of experiments x seeds, trained and evaluated in worker processes;
// sharded over MPI ranks under mpirun, or one group per Slurm array task with --task.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>

#include "agents/runtime.h"
#include "core/process_pool.h"
#include "experiments/src/cli_common.h"
#include "experiments/src/command.h"
#include "experiments/src/sweep.h"

#ifdef VALVERL_HAVE_MPI
#include <mpi.h>
#endif

namespace fs = std::filesystem;

namespace valverl {
namespace {

struct Cluster {
  int rank = 0, size = 1;
  bool mpi = false;
};

// MPI only when launched by a process manager: a plain `valverl sweep` stays MPI-free.
Cluster start_cluster(int* argc, char*** argv) {
  Cluster c;
#ifdef VALVERL_HAVE_MPI
  if (std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK")) {
    MPI_Init(argc, argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &c.rank);
    MPI_Comm_size(MPI_COMM_WORLD, &c.size);
    c.mpi = true;
  }
#else
  // Each copy would run the whole manifest, all of them writing the same runs.
  const char* size = std::getenv("OMPI_COMM_WORLD_SIZE");
  if (!size) size = std::getenv("PMI_SIZE");
  if (size && std::atoi(size) > 1)
    throw ConfigError(
        "this valverl was built without MPI (libopenmpi-dev was not found), so it cannot share a "
        "sweep between " +
        std::string(size) + " ranks: run it without mpirun (--jobs N), or rebuild");
#endif
  return c;
}

void stop_cluster(const Cluster& c) {
#ifdef VALVERL_HAVE_MPI
  if (c.mpi) {
    MPI_Barrier(MPI_COMM_WORLD);
    MPI_Finalize();
  }
#endif
}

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

void write_slurm(const Manifest& m, const std::string& sweep_path, const std::string& file,
                 const std::vector<std::string>& passthrough) {
  std::ofstream out(file);
  if (!out) throw ConfigError(file + ": cannot write");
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
      << self_executable() << " sweep " << fs::absolute(sweep_path).string() << " --out " << m.dir;
  for (const auto& a : passthrough) out << " " << a;
  out << " --jobs 1 --task $SLURM_ARRAY_TASK_ID\n";
}

int run_sweep(int argc, char** argv) {
  cxxopts::Options options("valverl sweep",
                           "Run a sweep: experiments x grid x seeds, then their evaluations");
  options.positional_help("SWEEP.yaml");
  options.add_options()("sweep", "Sweep file", cxxopts::value<std::string>())(
      "out", "Sweep directory (manifest, runs, evaluations, logs)", cxxopts::value<std::string>())(
      "jobs", "Worker processes (each single-threaded)", cxxopts::value<int>()->default_value("1"))(
      "episodes", "Training budget of every run (e.g. a smoke test)", cxxopts::value<int>())(
      "set", "Override for every training run, key=value (repeatable)",
      cxxopts::value<std::vector<std::string>>())("dry-run", "Print the manifest and run nothing")(
      "only", "Run only one phase: train, or eval (evaluates the runs that finished training)",
      cxxopts::value<std::string>())(
      "task", "Run only group K of the manifest (a Slurm array task)", cxxopts::value<int>())(
      "exec-evals",
      "Start every evaluation as a fresh process (each pays LibTorch's start-up) instead of a "
      "fork of this one")("emit-slurm", "Write a Slurm job-array script for this sweep and exit",
                          cxxopts::value<std::string>());
  options.parse_positional({"sweep"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (!r.count("sweep"))
    throw ConfigError("a sweep file is required (valverl sweep SWEEP.yaml --out DIR)");
  if (!r.count("out")) throw ConfigError("--out DIR is required");
  const std::string sweep_path = r["sweep"].as<std::string>();
  const int workers = r["jobs"].as<int>();
  if (workers < 1 || workers > 256)
    throw ConfigError("--jobs: value " + std::to_string(workers) + " is out of range [1, 256]");
  SweepOverrides ov;
  std::vector<std::string> passthrough;
  if (r.count("set")) {
    ov.set = r["set"].as<std::vector<std::string>>();
    for (const auto& s : ov.set) passthrough.insert(passthrough.end(), {"--set", s});
  }
  if (r.count("episodes")) {
    ov.episodes = r["episodes"].as<int>();
    if (ov.episodes < 0) throw ConfigError("--episodes: must be >= 0");
    passthrough.insert(passthrough.end(), {"--episodes", std::to_string(ov.episodes)});
  }
  const SweepConfig sweep = load_sweep(sweep_path);
  const Manifest m = expand_sweep(sweep, sweep_path, r["out"].as<std::string>(), ov);

  if (r.count("dry-run")) {
    print_json(m.to_json());
    return 0;
  }
  if (r.count("emit-slurm")) {
    fs::create_directories(m.dir + "/logs");
    write_slurm(m, sweep_path, r["emit-slurm"].as<std::string>(), passthrough);
    std::cerr << "wrote " << r["emit-slurm"].as<std::string>() << ": " << m.groups.size()
              << " array tasks\n";
    return 0;
  }

  Cluster cluster = start_cluster(&argc, &argv);
  if (cluster.rank == 0) {
    for (const char* d : {"", "/runs", "/evals", "/logs", "/traces"})
      fs::create_directories(m.dir + d);
    write_json_file(m.dir + "/manifest.json", m.to_json());
  }
#ifdef VALVERL_HAVE_MPI
  if (cluster.mpi) MPI_Barrier(MPI_COMM_WORLD);
#endif

  // My groups: all, one (--task), or every size-th (MPI rank).
  std::set<std::string> mine;
  if (r.count("task")) {
    const int k = r["task"].as<int>();
    if (k < 0 || k >= int(m.groups.size()))
      throw ConfigError("--task: value " + std::to_string(k) + " is out of range [0, " +
                        std::to_string(m.groups.size() - 1) + "]");
    mine.insert(m.groups[k]);
  } else {
    for (std::size_t g = 0; g < m.groups.size(); ++g)
      if (int(g % cluster.size) == cluster.rank) mine.insert(m.groups[g]);
  }

  const std::string exe = self_executable();
  std::map<std::string, const SweepJob*> by_id;
  for (const auto& j : m.jobs) by_id[j.id] = &j;
  int total = 0, done = 0, failed = 0, skipped = 0, already = 0, running = 0, interrupted = 0;
  // Training runs and evaluations take very different times: the ETA keeps them apart.
  std::map<std::string, double> busy_s;
  std::map<std::string, int> finished, pending;
  std::vector<std::string> failures;
  for (const auto& j : m.jobs)
    if (mine.count(j.group)) {
      ++total;
      if (!fs::exists(j.done)) ++pending[j.kind];
    }
  const std::string who =
      cluster.size > 1 ? "[sweep rank " + std::to_string(cluster.rank) + "] " : "[sweep] ";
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
  const std::string only = r.count("only") ? r["only"].as<std::string>() : "";
  if (!only.empty() && only != "train" && only != "eval")
    throw ConfigError("--only: value '" + only + "' is not one of {train, eval}");
  for (const char* phase : {"train", "eval"}) {
    if (!only.empty() && only != phase) {
      // Not run now, but what it finished earlier still counts towards the total.
      for (const auto& j : m.jobs)
        already += j.kind == phase && mine.count(j.group) && fs::exists(j.done);
      continue;
    }
    std::vector<Job> jobs;
    std::vector<const SweepJob*> chosen;
    // batch_seeds: a batch's pending train jobs, run as one process (its Job's id is the
    // batch's), in manifest order.
    std::map<std::string, std::vector<const SweepJob*>> batches;
    for (const auto& j : m.jobs) {
      if (j.kind != phase || !mine.count(j.group)) continue;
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
      // keeps its own exec'd process (a fresh address space for hours of work). Not under
      // MPI, which does not survive fork.
      const bool fork_eval = j.kind == "eval" && !cluster.mpi && !r.count("exec-evals");
      if (fork_eval) use_single_thread();  // no BLAS or OpenMP worker threads to fork
      if (fork_eval)
        job.run_in_child = [](const std::vector<std::string>& args) {
          std::vector<char*> argv;
          for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
          argv.push_back(nullptr);
          return run_command(static_cast<int>(args.size()), argv.data());
        };
      jobs.push_back(job);
      chosen.push_back(&j);
    }
    // The evaluations that need no training (controllers: the oracle's take seconds where a
    // policy's take a fraction of one) first, so that the short ones fill the workers at the
    // end instead of a long one running alone.
    {
      std::vector<std::size_t> order(jobs.size());
      for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
      std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) {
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
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::fprintf(stderr,
               "%sfinished in %.1f s: %d done now, %d done earlier, %d failed, %d skipped\n",
               who.c_str(), wall, done, already, failed, skipped);
  if (pool_interrupted())
    std::fprintf(stderr,
                 "%sinterrupted: %d jobs stopped and the rest not started; the same command "
                 "resumes the sweep\n",
                 who.c_str(), interrupted);
  for (const auto& f : failures) std::fprintf(stderr, "%s  failed: %s\n", who.c_str(), f.c_str());
  // The sweep's history (one line per invocation and rank), for the report's wall times.
  {
    const std::time_t end = std::time(nullptr);
    const nlohmann::json h = {{"command", command_line(argc, argv)},
                              {"rank", cluster.rank},
                              {"ranks", cluster.size},
                              {"workers", workers},
                              {"wall_s", wall},
                              {"finished_unix", end},
                              {"done", done},
                              {"done_earlier", already},
                              {"failed", failed},
                              {"skipped", skipped},
                              {"interrupted", pool_interrupted()},
                              {"task", r.count("task") ? r["task"].as<int>() : -1}};
    std::ofstream(m.dir + "/sweep_history.jsonl", std::ios::app) << h.dump() << "\n";
  }
  int bad = failed + skipped + (pool_interrupted() ? 1 : 0);
#ifdef VALVERL_HAVE_MPI
  if (cluster.mpi) {
    int all_bad = 0;
    MPI_Allreduce(&bad, &all_bad, 1, MPI_INT, MPI_SUM, MPI_COMM_WORLD);
    bad = all_bad;
  }
#endif
  stop_cluster(cluster);
  if (pool_interrupted()) return 130;
  return bad ? 1 : 0;
}

}  // namespace
VALVERL_COMMAND(sweep,
                "Run a sweep of experiments x seeds and their evaluations (pool, MPI, Slurm)",
                run_sweep);
}  // namespace valverl
