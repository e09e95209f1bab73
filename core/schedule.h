// Reference schedules of the tracking tasks: what y_ref_t is at each step of an episode.
//
// A schedule is named by a spec, in a config file or on the command line,
//
//   random                  one uniform reference per episode (training, section II-C)
//   steps:1.5s              a new uniform reference every 1.5 s
//   sine:4s,low=0.3         name:argument, then key=value pairs, any key of the schedule
//   {type: sine, period_s: 4, low: 0.3}    the same as a YAML mapping (or as its text)
//
// and built from the registry (one VALVERL_REGISTER line per schedule, envs/schedules/);
// docs/schedules.md lists them with their keys. The env drives it:
//
//   y_ref = schedule.reference(0, rng);            // at reset
//   for (t = 1; ...; ++t) {
//     ... step ...                                 // the cost of step t uses the old y_ref
//     y_ref = schedule.reference(t, rng);          // what the observation of sample t shows
//   }
//
// Randomness comes only from the caller's `rng` (the env's reference stream), so the env
// keeps control of determinism: the same seed gives every controller the same references.
// No LibTorch and no valve types here.
#pragma once

#include <yaml-cpp/yaml.h>

#include <limits>
#include <memory>
#include <string>

#include "core/config.h"
#include "core/random.h"
#include "core/registry.h"

namespace valverl {

// What a schedule is built for.
struct ScheduleContext {
  // The control period [s] of the env the schedule drives. No default: the caller sets it
  // from the env's spec (or its config), and make_schedule refuses an unset one.
  double period_s = std::numeric_limits<double>::quiet_NaN();
  int episode_steps = 100;     // steps per episode (the time limit)
  double reference_min = 0.1;  // every reference lies in [reference_min, reference_max]
  double reference_max = 0.9;
  std::string file = "config";   // for error messages: the file (or "command line") ...
  std::string key = "schedule";  // ... and the key path of the spec
  // Set by make_schedule for the factory: the registered name, the spec's keys as a
  // mapping without `type`, and the text after ':' of a string spec (empty if none).
  std::string type;
  YAML::Node config;
  std::string argument;
};

class Schedule {
 public:
  static constexpr const char* kKind = "schedule";
  virtual ~Schedule() = default;
  // The reference in force from sample `step` of the episode until the next call: called
  // with step 0 at reset, then 1, 2, ... after each step, in order. Random schedules draw
  // from `rng`; the others do not touch it.
  virtual double reference(int step, Rng& rng) = 0;
  // One line: the schedule and its resolved keys.
  virtual std::string describe() const = 0;
  // `type` and every key with its default filled in (a mapping make_schedule accepts).
  virtual YAML::Node resolved_config() const = 0;
};

using ScheduleRegistry = Registry<Schedule, const ScheduleContext&>;

// Builds the schedule a string spec names (grammar above); ConfigError naming ctx.file,
// ctx.key and what is allowed if the name is unknown or a key is bad.
std::unique_ptr<Schedule> make_schedule(const std::string& spec, ScheduleContext ctx);
// The same from YAML: a scalar is a string spec, a mapping has `type:` and the keys.
std::unique_ptr<Schedule> make_schedule(const YAML::Node& spec, ScheduleContext ctx);

// Reads a schedule's typed config (a struct with visit(), see core/config.h) from the
// factory's context. `initial` holds the defaults (some depend on the context, e.g. the
// reference range). The string spec's argument goes to the key T::kArgument (nullptr: the
// schedule takes none). Keys ending in `_s` also accept durations such as 1.5s or 200ms.
template <class T>
T read_schedule_config(const ScheduleContext& ctx, T initial);
// The same with T's own defaults: T(ctx) where T takes the context, else T{}.
template <class T>
T read_schedule_config(const ScheduleContext& ctx);

// A schedule's resolved_config(): its config's keys as read, under `type: NAME`.
template <class T>
YAML::Node schedule_yaml(const T& config, const char* name) {
  YAML::Node n = to_yaml(config);
  n["type"] = name;
  return n;
}

// A schedule's documentation for the registry (`valverl config --describe schedule`): the
// keys of T with its defaults for a default context (ScheduleContext{}), and which key the
// spec's argument sets. Registered as VALVERL_REGISTER(ScheduleRegistry, name, factory,
// document_schedule<T>).
template <class T>
PluginDoc document_schedule();

// The one registration line of a schedule class S built as S(config, ctx) from its config T:
// the config read and validated at the edge, its documentation for `config --describe`.
#define VALVERL_REGISTER_SCHEDULE(NAME, S, T)                                             \
  VALVERL_REGISTER(                                                                       \
      ::valverl::ScheduleRegistry, NAME,                                                  \
      [](const ::valverl::ScheduleContext& ctx) -> std::unique_ptr<::valverl::Schedule> { \
        return std::make_unique<S>(::valverl::read_schedule_config<T>(ctx), ctx);         \
      },                                                                                  \
      ::valverl::document_schedule<T>)

// ---- details ------------------------------------------------------------------------------

namespace schedule_detail {
// The context's mapping with the argument stored under `argument_key`, durations in seconds.
YAML::Node prepare(const ScheduleContext& ctx, const char* argument_key);
}  // namespace schedule_detail

template <class T>
PluginDoc document_schedule() {
  PluginDoc d;
  if constexpr (std::is_constructible_v<T, const ScheduleContext&>)
    d.keys = document_config(T(ScheduleContext{}));
  else
    d.keys = document_config(T{});
  if (T::kArgument)
    d.note = std::string("the spec's argument (name:ARG) sets `") + T::kArgument + "`";
  return d;
}

template <class T>
T read_schedule_config(const ScheduleContext& ctx, T initial) {
  YamlReader reader(schedule_detail::prepare(ctx, T::kArgument), ctx.file, ctx.key);
  initial.visit(reader);
  reader.finish();
  initial.validate(reader, ctx);
  return initial;
}

template <class T>
T read_schedule_config(const ScheduleContext& ctx) {
  if constexpr (std::is_constructible_v<T, const ScheduleContext&>)
    return read_schedule_config(ctx, T(ctx));
  else
    return read_schedule_config(ctx, T{});
}

}  // namespace valverl
