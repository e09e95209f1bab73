#include "core/process_pool.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <stdexcept>

namespace valverl {

namespace {
volatile sig_atomic_t g_interrupted = 0;
void on_signal(int) { g_interrupted = 1; }

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

bool pool_interrupted() { return g_interrupted != 0; }

std::string self_executable() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) throw std::runtime_error("cannot resolve /proc/self/exe");
  buf[n] = 0;
  return buf;
}

std::vector<JobResult> run_jobs(const std::vector<Job>& jobs, int workers,
                                const PoolCallbacks& callbacks) {
  if (workers < 1) workers = 1;
  std::vector<JobResult> results(jobs.size());
  std::map<pid_t, std::size_t> running;
  std::map<pid_t, double> started_at;
  struct sigaction sa {
  }, old_int{}, old_term{};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);
  g_interrupted = 0;

  // Started jobs, and the ids of the finished ones (what `after` waits for).
  std::vector<bool> started(jobs.size(), false);
  std::size_t unstarted = jobs.size(), first_unstarted = 0;
  std::map<std::string, bool> finished;  // id -> finished; only ids of this call
  for (const auto& j : jobs) finished[j.id] = false;
  auto can_start = [&](std::size_t i) {
    const auto it = jobs[i].after.empty() ? finished.end() : finished.find(jobs[i].after);
    return it == finished.end() || it->second;
  };
  auto reap_one = [&]() {
    int status = 0;
    const pid_t pid = waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno == EINTR) return;
      throw std::runtime_error(std::string("waitpid: ") + std::strerror(errno));
    }
    auto it = running.find(pid);
    if (it == running.end()) return;
    JobResult& r = results[it->second];
    r.id = jobs[it->second].id;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    r.wall_s = now_s() - started_at[pid];
    finished[r.id] = true;
    if (callbacks.finished) callbacks.finished(jobs[it->second], r);
    running.erase(it);
  };

  bool forwarded = false;
  while (unstarted > 0 || !running.empty()) {
    if (g_interrupted && !forwarded) {
      for (const auto& kv : running) kill(kv.first, SIGINT);
      forwarded = true;
    }
    while (!g_interrupted && unstarted > 0 && static_cast<int>(running.size()) < workers) {
      while (started[first_unstarted]) ++first_unstarted;
      std::size_t next = first_unstarted;
      while (next < jobs.size() && (started[next] || !can_start(next))) ++next;
      // All that is left waits for running jobs; with none running, a wait that can never
      // end (a cycle of afters) starts the first anyway.
      if (next == jobs.size()) {
        if (!running.empty()) break;
        next = first_unstarted;
      }
      const Job& job = jobs[next];
      std::vector<char*> argv;
      for (const auto& a : job.argv) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      const pid_t parent = getpid();
      std::fflush(nullptr);  // or a child that does not exec writes this process's buffers too
      const pid_t pid = fork();
      if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
      if (pid == 0) {
        // A worker must not outlive its pool: if the pool is killed (SIGKILL, the OOM killer)
        // a restarted sweep would run the same job beside the orphan, both writing one run.
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        if (getppid() != parent) _exit(137);  // the pool died before prctl took effect
        signal(SIGINT, SIG_DFL);
        signal(SIGTERM, SIG_DFL);
        setenv("OMP_NUM_THREADS", "1", 0);
        setenv("OPENBLAS_NUM_THREADS", "1", 0);
        if (!job.log_path.empty()) {
          const int fd = open(job.log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
          if (fd >= 0) {
            dup2(fd, 1);
            dup2(fd, 2);
            close(fd);
          }
        }
        if (job.run_in_child) {
          int code = 1;
          try {
            code = job.run_in_child({job.argv.begin() + 1, job.argv.end()});
          } catch (const std::exception& e) {
            std::fprintf(stderr, "%s: %s\n", job.id.c_str(), e.what());
          }
          std::fflush(nullptr);
          _exit(code);  // not exit(): this process's atexit handlers and statics are the pool's
        }
        execv(argv[0], argv.data());
        std::perror(("exec " + job.argv[0]).c_str());
        _exit(127);
      }
      running[pid] = next;
      started_at[pid] = now_s();
      started[next] = true;
      --unstarted;
      if (callbacks.started) callbacks.started(job);
    }
    if (running.empty()) break;  // interrupted before everything started
    reap_one();
  }
  for (std::size_t i = 0; i < jobs.size(); ++i)
    if (!started[i]) {
      results[i].id = jobs[i].id;
      results[i].exit_code = 130;  // never started: interrupted
    }
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  return results;
}

}  // namespace valverl
