// valverl config --describe [SECTION]: every key an experiment YAML may hold, with its default,
// what is allowed and its doc line, from the config structs' visitors (core/config.h
// DocCollector) through the registries (core/registry.h PluginDoc): the experiment's top
// level and `eval:`, then every registered env, agent, base learner, guide, network and
// schedule. SECTION picks a part: `agent`, `agent.td3`, `network.mlp`, `eval`, `agent.td3.gamma`.
#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "agents/guided.h"
#include "agents/guides/guide.h"
#include "agents/networks/network.h"
#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/agent.h"
#include "core/env.h"
#include "core/schedule.h"
#include "core/trainer.h"

namespace valverl {
namespace {

// One section of an experiment YAML: the experiment's own keys, `eval:`, or one plug-in.
struct Section {
  std::string name;  // "experiment", "eval", "agent.td3", ...
  std::string kind;  // the registry's section ("agent", "base", ...); empty for the experiment's
  std::string what;  // one line: where in the YAML it goes
  bool documented = true;
  PluginDoc doc;
};

// The registries, in the order an experiment YAML reads. `base` is where PAG's base learner
// takes its keys from (agent: {type: pag, base: sac, ...}).
struct Kind {
  const char* name;
  const char* what;  // where its section goes, NAME standing for the plug-in's name
  std::vector<std::string> (*names)();
  std::optional<PluginDoc> (*doc)(const std::string&);
};
template <class R>
std::vector<std::string> names_of() {
  return R::instance().names();
}
template <class R>
std::optional<PluginDoc> doc_of(const std::string& name) {
  return R::instance().documentation(name);
}
const std::vector<Kind>& kinds() {
  static const std::vector<Kind> k = {
      {"env", "env: {type: NAME, ...}", names_of<EnvRegistry>, doc_of<EnvRegistry>},
      {"agent", "agent: {type: NAME, ...}", names_of<AgentRegistry>, doc_of<AgentRegistry>},
      {"base", "agent: {type: pag, base: NAME, ...}: the base learner's keys",
       names_of<BaseLearnerRegistry>, doc_of<BaseLearnerRegistry>},
      {"guide", "guide: {type: NAME, ...}", names_of<GuideRegistry>, doc_of<GuideRegistry>},
      {"network", "agent: {network: {type: NAME, ...}} (also actor_network, critic_network)",
       names_of<NetworkRegistry>, doc_of<NetworkRegistry>},
      {"schedule", "env: {schedule: NAME[:ARG][,key=value]} or {type: NAME, ...}",
       names_of<ScheduleRegistry>, doc_of<ScheduleRegistry>},
  };
  return k;
}

std::vector<Section> all_sections() {
  std::vector<Section> out;
  Section top{"experiment", "", "the top level of an experiment YAML", true, {}};
  for (const auto& row : document_config(ExperimentConfig{}))
    if (row.key.rfind("eval.", 0) != 0) top.doc.keys.push_back(row);
  top.doc.keys.push_back({"eval", "", "", "periodic deterministic evaluation", true});
  out.push_back(top);
  out.push_back({"eval", "", "eval: {...}", true, {document_config(EvalConfig{}), ""}});
  for (const Kind& k : kinds()) {
    for (const std::string& name : k.names()) {
      std::string what = k.what;
      for (auto at = what.find("NAME"); at != std::string::npos; at = what.find("NAME", at))
        what.replace(at, 4, name);
      Section s{std::string(k.name) + "." + name, k.name, what, true, {}};
      if (auto d = k.doc(name))
        s.doc = *d;
      else
        s.documented = false;
      out.push_back(s);
    }
  }
  return out;
}

// Where a YAML::Node field's keys are documented: `network`, `actor_network` -> network.*,
// `hardware` of a valve env -> env.hardware (a registered env of that name).
std::string see_also(const Section& s, const std::string& key) {
  const std::string leaf = key.substr(key.rfind('.') + 1);
  if (s.name == "experiment" && leaf == "eval") return "eval";
  for (const Kind& k : kinds()) {
    const std::string kind = k.name;
    if (leaf == kind) return kind + ".*";
    if (leaf.size() > kind.size() + 1 &&
        leaf.compare(leaf.size() - kind.size() - 1, std::string::npos, "_" + kind) == 0)
      return kind + ".*";
  }
  if (!s.kind.empty())
    for (const Kind& k : kinds())
      if (s.kind == k.name)
        for (const std::string& n : k.names())
          if (n == leaf) return s.kind + "." + n;
  return "";
}

std::string default_text(const Section& s, const DocCollector::Row& row) {
  if (!row.section) return row.default_value;
  const std::string see = see_also(s, row.key);
  return see.empty() ? "section" : "section (see " + see + ")";
}

// The sections SECTION names, with their rows cut to a key if it names one.
std::vector<Section> select(const std::vector<Section>& all, const std::string& want) {
  if (want.empty()) return all;
  std::vector<Section> out;
  for (const Section& s : all)
    if (s.name == want || s.name.rfind(want + ".", 0) == 0) out.push_back(s);
  if (!out.empty()) return out;
  // agent.td3.gamma, env.valve.noise: the rows of one section under a key.
  for (const Section& s : all) {
    if (want.rfind(s.name + ".", 0) != 0) continue;
    const std::string key = want.substr(s.name.size() + 1);
    Section cut = s;
    cut.doc.keys.clear();
    for (const auto& row : s.doc.keys)
      if (row.key == key || row.key.rfind(key + ".", 0) == 0) cut.doc.keys.push_back(row);
    if (!cut.doc.keys.empty()) return {cut};
  }
  std::string valid = "experiment, eval";
  for (const Kind& k : kinds()) valid += std::string(", ") + k.name;
  for (const Section& s : all)
    if (!s.kind.empty()) valid += ", " + s.name;
  throw ConfigError("--describe: unknown section '" + want + "' (valid: " + valid +
                    "; or SECTION.KEY)");
}

void print_text(const std::vector<Section>& sections) {
  bool first = true;
  for (const Section& s : sections) {
    if (!first) std::cout << "\n";
    first = false;
    std::cout << s.name << "  (" << s.what << ")\n";
    if (!s.documented) {
      std::cout << "  (no documentation registered)\n";
      continue;
    }
    std::size_t wk = 3, wd = 7, wa = 7;
    for (const auto& row : s.doc.keys) {
      wk = std::max(wk, row.key.size());
      wd = std::max(wd, default_text(s, row).size());
      wa = std::max(wa, row.allowed.size());
    }
    if (!s.doc.keys.empty())
      std::cout << fmt::format("  {:<{}}  {:<{}}  {:<{}}  {}\n", "key", wk, "default", wd,
                               "allowed", wa, "doc");
    for (const auto& row : s.doc.keys)
      std::cout << fmt::format("  {:<{}}  {:<{}}  {:<{}}  {}\n", row.key, wk, default_text(s, row),
                               wd, row.allowed, wa, row.doc);
    if (s.doc.keys.empty()) std::cout << "  (no keys)\n";
    if (!s.doc.note.empty()) std::cout << "  note: " << s.doc.note << "\n";
  }
}

void print_json_sections(const std::vector<Section>& sections) {
  nlohmann::ordered_json j = nlohmann::ordered_json::object();
  for (const Section& s : sections) {
    nlohmann::ordered_json keys = nlohmann::ordered_json::array();
    for (const auto& row : s.doc.keys) {
      nlohmann::ordered_json k;
      k["key"] = row.key;
      k["default"] =
          row.section ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(row.default_value);
      k["allowed"] = row.allowed;
      k["doc"] = row.doc;
      if (row.section) k["section"] = see_also(s, row.key);
      keys.push_back(k);
    }
    j[s.name] = {
        {"where", s.what}, {"documented", s.documented}, {"note", s.doc.note}, {"keys", keys}};
  }
  std::cout << j.dump(2) << std::endl;
}

int run_config(int argc, char** argv) {
  cxxopts::Options options("valverl config",
                           "The keys of an experiment YAML: every registered env, agent, base "
                           "learner, guide, network and schedule, the top level and eval, each "
                           "key with its default, what is allowed and a doc line");
  options.positional_help("--describe [SECTION]");
  options.add_options()("describe",
                        "Describe the keys (of SECTION: experiment, eval, agent, agent.td3, "
                        "network.mlp, agent.td3.gamma, ...)")(
      "section", "The section to describe", cxxopts::value<std::string>()->default_value(""))(
      "json", "Print one JSON object: section -> {where, documented, note, keys}");
  options.parse_positional({"section"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (!r.count("describe"))
    throw ConfigError("nothing to do: give --describe [SECTION] (see --help)");
  const auto sections = select(all_sections(), r["section"].as<std::string>());
  if (r.count("json"))
    print_json_sections(sections);
  else
    print_text(sections);
  return 0;
}

}  // namespace
VALVERL_COMMAND(config, "The keys of an experiment YAML: defaults, ranges, docs (--describe)",
                run_config);
}  // namespace valverl
