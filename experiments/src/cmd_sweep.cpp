// valverl sweep: a grid of experiments x seeds, trained and evaluated in worker processes;
// sharded over MPI ranks under mpirun, or one group per Slurm array task with --task.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/process_pool.h"
#include "study/sweep.h"
#include "study/sweep_run.h"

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
    const std::string file = r["emit-slurm"].as<std::string>();
    std::ofstream out(file);
    if (!out) throw ConfigError(file + ": cannot write");
    out << slurm_script(m, self_executable(), sweep_path, passthrough);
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
  SweepRunOptions run;
  run.workers = workers;
  run.only = r.count("only") ? r["only"].as<std::string>() : "";
  run.groups =
      sweep_groups(m, r.count("task") ? r["task"].as<int>() : -1, cluster.rank, cluster.size);
  run.valverl = self_executable();
  // Not under MPI, which does not survive fork.
  if (!cluster.mpi && !r.count("exec-evals"))
    run.run_evaluation = [](const std::vector<std::string>& args) {
      std::vector<char*> argv;
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      return run_command(static_cast<int>(args.size()), argv.data());
    };
  run.who = cluster.size > 1 ? "[sweep rank " + std::to_string(cluster.rank) + "] " : "[sweep] ";
  const SweepRunResult res = run_sweep_jobs(m, run);
  const std::string& who = run.who;
  const double wall = res.wall_s;
  const int done = res.done, already = res.already, failed = res.failed, skipped = res.skipped,
            interrupted = res.interrupted;
  std::fprintf(stderr,
               "%sfinished in %.1f s: %d done now, %d done earlier, %d failed, %d skipped\n",
               who.c_str(), wall, done, already, failed, skipped);
  if (pool_interrupted())
    std::fprintf(stderr,
                 "%sinterrupted: %d jobs stopped and the rest not started; the same command "
                 "resumes the sweep\n",
                 who.c_str(), interrupted);
  for (const auto& f : res.failures)
    std::fprintf(stderr, "%s  failed: %s\n", who.c_str(), f.c_str());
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
