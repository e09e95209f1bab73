#include "study/sweep.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <tuple>

#include "core/config.h"
#include "core/lockstep.h"
#include "core/trainer.h"
#include "study/guide_comparison.h"
#include "study/throughput.h"

namespace fs = std::filesystem;

namespace valverl {

namespace {

std::string scalar_text(const YAML::Node& n) {
  if (n.IsScalar()) return n.Scalar();
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

// The cartesian product of the grid, keys in file order.
std::vector<std::vector<std::pair<std::string, std::string>>> grid_points(const SweepConfig& s,
                                                                          const std::string& file) {
  std::vector<std::vector<std::pair<std::string, std::string>>> points{{}};
  if (!s.grid || s.grid.IsNull()) return points;
  if (!s.grid.IsMap())
    throw ConfigError(file + ": key 'grid': expected a mapping of key path -> list");
  for (const auto& kv : s.grid) {
    const std::string key = kv.first.as<std::string>();
    if (!kv.second.IsSequence() || kv.second.size() == 0)
      throw ConfigError(file + ": key 'grid." + key + "': expected a non-empty list of values");
    std::vector<std::vector<std::pair<std::string, std::string>>> next;
    for (const auto& p : points)
      for (const auto& v : kv.second) {
        auto q = p;
        q.emplace_back(key, scalar_text(v));
        next.push_back(q);
      }
    points = next;
  }
  return points;
}

// The named override sets; one unnamed empty set when the sweep has none.
std::vector<std::pair<std::string, std::vector<std::string>>> variant_sets(
    const SweepConfig& s, const std::string& file) {
  if (!s.variants || s.variants.IsNull()) return {{"", {}}};
  if (!s.variants.IsMap())
    throw ConfigError(file + ": key 'variants': expected a mapping of name -> list of key=value");
  std::vector<std::pair<std::string, std::vector<std::string>>> out;
  for (const auto& kv : s.variants) {
    const std::string name = kv.first.as<std::string>();
    if (name.empty() || name.find("__") != std::string::npos)
      throw ConfigError(file + ": key 'variants." + name +
                        "': a variant needs a name without '__'");
    if (!kv.second.IsSequence())
      throw ConfigError(file + ": key 'variants." + name + "': expected a list of key=value");
    std::vector<std::string> sets;
    for (const auto& v : kv.second) {
      const std::string text = v.as<std::string>();
      if (text.find('=') == std::string::npos)
        throw ConfigError(file + ": key 'variants." + name + "': '" + text + "' is not key=value");
      sets.push_back(text);
    }
    out.emplace_back(name, sets);
  }
  return out;
}

// The evaluation's options; the noises are the valve task's keys, given to another env only
// when the scenario sets them (an env without them refuses the key, naming it).
std::vector<std::string> eval_args(const SweepEvaluation& e, bool valve_task) {
  std::vector<std::string> a = {"--schedule", e.schedule,
                                "--episodes", std::to_string(e.episodes),
                                "--seed",     std::to_string(e.seed)};
  if (valve_task || e.output_noise != 0.0)
    a.insert(a.end(), {"--output-noise", shortest_repr(e.output_noise)});
  if (valve_task || e.control_noise != 0.0)
    a.insert(a.end(), {"--control-noise", shortest_repr(e.control_noise)});
  if (e.steps > 0) a.insert(a.end(), {"--steps", std::to_string(e.steps)});
  return a;
}

nlohmann::json eval_tags(const SweepEvaluation& e) {
  return {{"scenario", e.name},
          {"schedule", e.schedule},
          {"output_noise", e.output_noise},
          {"control_noise", e.control_noise},
          {"eval_seed", e.seed}};
}

// Evaluation `e` of what `args` names (a trained policy or a controller), in `group`,
// after job `after` ("" = none).
SweepJob eval_job(const std::string& dir, const std::string& group, const std::string& after,
                  std::vector<std::string> args, const SweepEvaluation& e,
                  const nlohmann::json& tags, bool valve_task = true) {
  SweepJob ev;
  ev.id = group + "__" + e.name;
  ev.kind = "eval";
  ev.group = group;
  ev.after = after;
  const auto more = eval_args(e, valve_task);
  args.insert(args.end(), more.begin(), more.end());
  ev.done = dir + "/evals/" + ev.id + ".json";
  args.insert(args.end(), {"--out", dir + "/evals/" + ev.id + ".h5", "--json-out", ev.done});
  ev.args = std::move(args);
  ev.log = dir + "/logs/" + ev.id + ".log";
  ev.tags = tags;
  ev.tags.update(eval_tags(e));
  return ev;
}

// The training steps of a run of `root` (its resolved config) times the matrix products' FLOP
// of one gradient step from its networks' shapes: what the sweep orders its training jobs by.
// An estimate read loosely (the run validates its config itself): absent keys take the
// shipped defaults, an agent the FLOP count does not know costs as TD3.
double train_cost(const YAML::Node& root, int episodes_override) {
  auto num = [](const YAML::Node& n, double fallback) {
    try {
      return n && n.IsScalar() ? n.as<double>() : fallback;
    } catch (const YAML::Exception&) {
      return fallback;
    }
  };
  const YAML::Node agent = root["agent"];
  const YAML::Node env = root["env"];
  const double episodes = episodes_override >= 0 ? episodes_override : num(root["episodes"], 0);
  const double steps = episodes * num(env ? env["episode_steps"] : YAML::Node(), 100);
  const double updates =
      std::max(0.0, steps - num(agent ? agent["learning_starts"] : YAML::Node(), 1000)) *
      num(agent ? agent["updates_per_step"] : YAML::Node(), 1);
  std::vector<int> hidden{64, 64};
  const YAML::Node net = agent ? agent["network"] : YAML::Node();
  if (net && net.IsMap() && net["hidden"] && net["hidden"].IsSequence()) {
    hidden.clear();
    for (const auto& h : net["hidden"]) hidden.push_back(static_cast<int>(num(h, 64)));
  }
  auto text = [&](const char* key) {
    return agent && agent.IsMap() && agent[key] && agent[key].IsScalar() ? agent[key].Scalar()
                                                                         : std::string();
  };
  // The valve task's observation (4); another env's width moves only the first layer's share.
  const int batch = static_cast<int>(num(agent ? agent["batch_size"] : YAML::Node(), 256));
  double flop = learner_flop_per_step(text("type"), text("base"), 4, hidden, batch);
  if (flop <= 0) flop = learner_flop_per_step("td3", "", 4, hidden, batch);
  return updates * flop + steps;  // + steps: runs without updates still order by length
}

}  // namespace

namespace {
// A YAML scalar that reads back as `text` whatever it holds (--set parses its value as YAML).
std::string yaml_single_quoted(const std::string& text) {
  std::string q = "'";
  for (char ch : text) q += ch == '\'' ? std::string("''") : std::string(1, ch);
  return q + "'";
}
}  // namespace

SweepConfig load_sweep(const std::string& path) {
  SweepConfig s = read_config<SweepConfig>(load_yaml_file(path), path);
  if (s.experiments.empty() && s.controllers.types.empty())
    throw ConfigError(path + ": key 'experiments': a sweep needs experiments or controllers");
  if (s.seeds.empty()) throw ConfigError(path + ": key 'seeds': needs at least one seed");
  s.protocol = make_protocol(s.selection_seeds, path + ": key 'selection_seeds'", s.held_out_seeds,
                             path + ": key 'held_out_seeds'");
  return s;
}

Manifest expand_sweep(const SweepConfig& s, const std::string& sweep_path, const std::string& dir,
                      const SweepOverrides& overrides) {
  Manifest m;
  m.name = s.name;
  m.dir = fs::absolute(dir).string();
  m.protocol = s.protocol;
  const fs::path base = fs::absolute(sweep_path).parent_path();
  std::vector<SweepEvaluation> evaluations;
  if (s.evaluations && !s.evaluations.IsNull()) {
    if (!s.evaluations.IsSequence())
      throw ConfigError(sweep_path + ": key 'evaluations': expected a list");
    for (std::size_t i = 0; i < s.evaluations.size(); ++i)
      evaluations.push_back(read_config<SweepEvaluation>(s.evaluations[i], sweep_path,
                                                         "evaluations[" + std::to_string(i) + "]"));
  }
  std::set<std::string> seen;
  for (const auto& e : evaluations)
    if (!seen.insert(e.name).second)
      throw ConfigError(sweep_path + ": key 'evaluations': the name '" + e.name +
                        "' is used twice");

  const auto points = grid_points(s, sweep_path);
  const auto variants = variant_sets(s, sweep_path);
  // (label, valve, seed) -> the experiment whose run it is: two runs there would be pooled.
  std::map<std::tuple<std::string, std::string, int>, std::string> labelled;
  std::set<std::string> batches_probed;  // batch_seeds: the batches whose agent was built
  // Variant by variant: a sweep cut short has whole variants, every valve and seed of each.
  for (const auto& [variant, variant_set] : variants)
    for (const auto& exp_rel : s.experiments) {
      const fs::path exp = fs::weakly_canonical(base / exp_rel);
      if (!fs::exists(exp))
        throw ConfigError(sweep_path + ": key 'experiments': " + exp.string() + " does not exist");
      for (const auto& point : points) {
        for (int seed : s.seeds) {
          std::vector<std::string> sets = variant_set;
          if (!variant.empty()) {
            const YAML::Node plain = load_yaml_file(exp.string());
            const std::string name =
                plain["name"] ? plain["name"].as<std::string>() : exp.stem().string();
            sets.push_back("name=" + name + "__" + variant);
          }
          for (const auto& [k, v] : point) sets.push_back(k + "=" + v);
          sets.insert(sets.end(), s.set.begin(), s.set.end());
          sets.insert(sets.end(), overrides.set.begin(), overrides.set.end());
          YAML::Node root = load_yaml_file(exp.string());
          apply_overrides(root, sets);
          // The runs' env in the study's tables: the valve, or the env's spec name.
          const std::string valve = env_key(root["env"], exp.string());
          const bool valve_task = is_valve_section(root["env"]);
          const std::string agent = agent_name(root["agent"]);
          // The runs' row in valverl stats, report and curves: the experiment's label (else the
          // agent), with the grid's values other than the valve (a grid over agent.tau is as
          // many rows as values, not one pooled row). The run's config carries it, so that
          // what reads a run alone (curves) labels it alike.
          std::string label =
              root["label"] && root["label"].IsScalar() && !root["label"].Scalar().empty()
                  ? root["label"].Scalar()
                  : agent;
          std::string grid_label;
          for (const auto& [k, v] : point)
            if (k != "env.valve") grid_label += (grid_label.empty() ? "" : " ") + k + "=" + v;
          if (!grid_label.empty()) {
            label += "[" + grid_label + "]";
            sets.push_back("label=" + yaml_single_quoted(label));
          }
          const std::string row = variant.empty() ? label : label + ":" + variant;
          const auto [where, fresh] = labelled.try_emplace({row, valve, seed}, exp.string());
          if (!fresh && where->second != exp.string())
            throw ConfigError(sweep_path + ": key 'experiments': " + where->second + " and " +
                              exp.string() + " both give runs labelled '" + row + "' on " + valve +
                              " (seed " + std::to_string(seed) +
                              "), which valverl stats and report would pool as one; give one "
                              "of them a `label:` key (its row in the tables)");

          std::string id = exp.stem().string();
          if (!variant.empty()) id += "__" + variant;
          nlohmann::json grid = nlohmann::json::object();
          for (const auto& [k, v] : point) {
            id += "__" + k + "=" + v;
            grid[k] = v;
          }
          const std::string batch = id;  // the runs that differ only in their seed
          id += "__seed" + std::to_string(seed);
          const std::string run_dir = m.dir + "/runs/" + id;
          SweepJob train;
          train.id = id;
          train.kind = "train";
          train.group = id;
          train.args = {"train", exp.string(), "--seed", std::to_string(seed), "--out", run_dir};
          if (overrides.episodes >= 0)
            train.args.insert(train.args.end(), {"--episodes", std::to_string(overrides.episodes)});
          for (const auto& kv : sets) train.args.insert(train.args.end(), {"--set", kv});
          if (s.batch_seeds && batches_probed.insert(batch).second) {
            // Refused here, not by each batch's process at run time: built once, as `valverl
            // train --batched` does, an agent whose networks batch marks itself.
            const int marks = lockstep::batched_marks();
            load_experiment(root, exp.string());
            if (lockstep::batched_marks() == marks)
              throw ConfigError(
                  sweep_path + ": key 'batch_seeds': " + exp.string() + "'s agent '" + agent +
                  "' does not train on the fast TD3 networks (agents/td3_fast.cpp), the only "
                  "ones whose calls batch over seeds: td3, pirl and pag over td3 with plain ReLU "
                  "MLP networks and backend auto or fast do. Set batch_seeds: false");
          }
          if (s.batch_seeds) {
            train.batch = batch;
            train.batch_args = train.args;
            train.batch_args[2] = "--seeds";
            train.batch_args[3] = "{seeds}";
            train.batch_args[5] = m.dir + "/runs/" + batch + "__seed{seed}";
            train.batch_args.insert(train.batch_args.begin() + 6, "--batched");
          }
          train.cost = train_cost(root, overrides.episodes);
          train.done = run_dir + "/DONE";
          train.log = m.dir + "/logs/" + id + ".log";
          train.tags = {{"experiment", exp.stem().string()},
                        {"agent", agent},
                        {"label", row},
                        {"valve", valve},
                        {"seed", seed},
                        {"variant", variant},
                        {"grid", grid}};
          m.groups.push_back(id);
          m.jobs.push_back(train);
          // A valve task is evaluated on its valve alone, as the paper's study does; another
          // env on the run's own env section (its config.yaml, written by the training run).
          const std::vector<std::string> env_args =
              valve_task ? std::vector<std::string>{"--valve", valve}
                         : std::vector<std::string>{"--env", run_dir + "/config.yaml"};
          for (const auto& e : evaluations) {
            std::vector<std::string> args = {"eval", "--policy", run_dir};
            args.insert(args.end(), env_args.begin(), env_args.end());
            m.jobs.push_back(eval_job(m.dir, id, id, args, e, train.tags, valve_task));
          }
        }
      }
    }
  for (const auto& type : s.controllers.types) {
    for (const auto& valve : s.controllers.valves) {
      const std::string group = type + "_" + valve;
      m.groups.push_back(group);
      const nlohmann::json tags = {{"experiment", group},
                                   {"agent", type},
                                   {"valve", valve},
                                   {"seed", nullptr},
                                   {"grid", nlohmann::json::object()}};
      // The oracle reads the plant's true state, not the observation: its evaluations that
      // differ only in output noise plan the same controls. The first of a valve, schedule
      // and seed records them (eval --oracle-trace), the others wait for it and replay.
      std::map<std::string, std::string> first_of_trace;
      for (const auto& e : evaluations) {
        std::vector<std::string> args = {"eval", "--controller", type, "--valve", valve};
        std::string trace;
        if (type == "oracle") {
          trace = m.dir + "/traces/" + group + "__" + e.schedule + "__seed" +
                  std::to_string(e.seed) + "__" + std::to_string(e.episodes) + "x" +
                  std::to_string(e.steps) + ".bin";
          args.insert(args.end(), {"--oracle-trace", trace});
        }
        m.jobs.push_back(eval_job(m.dir, group, "", args, e, tags));
        if (trace.empty()) continue;
        const auto [it, first] = first_of_trace.emplace(trace, m.jobs.back().id);
        if (!first) m.jobs.back().wait_for = it->second;
      }
    }
  }
  std::set<std::string> ids;
  for (const auto& j : m.jobs)
    if (!ids.insert(j.id).second)
      throw ConfigError(sweep_path + ": two runs have the id '" + j.id + "'");
  return m;
}

nlohmann::json Manifest::to_json() const {
  nlohmann::json j = {
      {"name", name}, {"dir", dir}, {"groups", groups}, {"protocol", protocol.to_json()}};
  j["jobs"] = nlohmann::json::array();
  for (const auto& job : jobs)
    j["jobs"].push_back({{"id", job.id},
                         {"kind", job.kind},
                         {"group", job.group},
                         {"args", job.args},
                         {"done", job.done},
                         {"after", job.after},
                         {"log", job.log},
                         {"tags", job.tags}});
  for (std::size_t k = 0; k < jobs.size(); ++k)
    if (!jobs[k].wait_for.empty()) j["jobs"][k]["wait_for"] = jobs[k].wait_for;
  for (std::size_t k = 0; k < jobs.size(); ++k)
    if (!jobs[k].batch.empty()) {
      j["jobs"][k]["batch"] = jobs[k].batch;
      j["jobs"][k]["batch_args"] = jobs[k].batch_args;
    }
  return j;
}

}  // namespace valverl
