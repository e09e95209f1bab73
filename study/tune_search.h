// Hyperparameter searches over training runs (`valverl tune-hp`): the search file's schema,
// checked against the experiment's own config schema (each bound and each choice is loaded
// into the experiment as `valverl train --set` would load it) and resolved into the JSON that
// tools/tune_hp.py runs with Optuna (TPE sampler, median pruner on the runs' evaluation table,
// SQLite storage that several machines can share). A bad file fails here, before any run
// starts, with the file, the key and what is allowed.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace valverl {

struct TuneSearchRequest {
  std::optional<int> episodes;  // replaces the search's per-trial budget
  std::string out;              // the trials' runs (default runs/tune/NAME)
  std::string storage;          // Optuna storage (default sqlite:///OUT/study.db)
  std::string study_name;       // default: the search's name
  int trials = 0;               // trials this invocation adds
  int jobs = 1;                 // trials at a time
  std::string valverl;          // the binary each trial runs
};

// The resolved search of SEARCH.yaml `file`. Throws ConfigError naming the file and the key.
nlohmann::json resolve_tune_search(const std::string& file, const TuneSearchRequest& req);

}  // namespace valverl
