// One HDF5 file per run (schema in docs/run-format.md, readable with h5py):
//
//   /                      attributes: valverl_version, git_describe, seed, command, created
//   /config                string dataset: the resolved config as YAML text
//   /steps/<column>        1-D float64, chunked, one row per env step of every logged episode:
//                          episode, t, time_s, reference, angle, control, cost (+ extra columns;
//                          a multi-input env's channels 2.. each a column of its name)
//   /tables/<name>/<col>   1-D float64, chunked, one row per append_row(name, ...): per-episode
//                          summaries ("episodes"), learning curves ("train", "eval"), ...
//
// Steps are buffered in memory and written with the episode's summary in end_episode(),
// which then flushes the file. Between flushes the file is not touched, so a crash or a
// SIGKILL loses at most the episode in flight and leaves a readable file.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/action.h"

namespace valverl {

struct RunMeta {
  std::string config_yaml;  // resolved config
  uint64_t seed = 0;
  std::string command;  // the command line that produced the run
  // A multi-input env's channels after the first (EnvSpec::actions names), one /steps column
  // each beside `control` (the first channel's); empty for a single-input env.
  std::vector<std::string> more_controls = {};
};

// One env step as logged.
struct StepRecord {
  double t = 0;  // step index within the episode
  double time_s = 0;
  double reference = 0;
  double angle = 0;    // sensor reading (what the cost uses)
  double control = 0;  // control after clamping to U
  double cost = 0;
  double plate_angle = 0;      // true angle (NaN on hardware)
  double applied_control = 0;  // after injected control noise
  double observed_angle = 0;   // what the controller saw (with injected output noise)
  // Every channel's control after clamping (the step's StepInfo::control), read for the
  // columns of RunMeta::more_controls; may be null for a single-input env.
  const Action* controls = nullptr;
};

using Row = std::vector<std::pair<std::string, double>>;

class RunLog {
 public:
  // Creates (truncates) `path` and writes the metadata and config.
  static RunLog create(const std::string& path, const RunMeta& meta);
  // Opens an existing run for appending (resume); tables keep their rows.
  static RunLog open_append(const std::string& path);

  RunLog(RunLog&&) noexcept;
  RunLog& operator=(RunLog&&) noexcept;
  ~RunLog();

  void record_step(double episode, const StepRecord& s);
  // Writes the buffered steps, appends `summary` to table "episodes" (if not empty), flushes.
  void end_episode(const Row& summary);
  // Appends one row to table `name` (columns created on first use; a later row must name
  // the same columns). Not flushed until the next end_episode() or flush().
  void append_row(const std::string& name, const Row& row);
  void flush();
  // Rows in table `name` (0 if absent): used by resume to check where the log stands.
  int64_t rows(const std::string& name) const;
  // Truncates table `name` to `n` rows (resume rewinds to the checkpoint's episode).
  void truncate(const std::string& name, int64_t n);
  void set_attribute(const std::string& name, const std::string& value);
  const std::string& path() const;

 private:
  struct Impl;
  explicit RunLog(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Reading back (tests, `curves`, `report`): a column of a table, or of /steps.
std::vector<double> read_column(const std::string& path, const std::string& dataset);
std::string read_string_dataset(const std::string& path, const std::string& dataset);
std::string read_attribute(const std::string& path, const std::string& name);

}  // namespace valverl
