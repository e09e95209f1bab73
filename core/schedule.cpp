#include "core/schedule.h"

#include <cctype>
#include <cmath>
#include <cstdlib>

namespace valverl {

namespace {

std::string trim(const std::string& s) {
  std::size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

[[noreturn]] void fail(const ScheduleContext& ctx, const std::string& what) {
  throw ConfigError(ctx.file + ": key '" + ctx.key + "': " + what);
}

// A schedule dates its samples by the period of the env it drives (sine, chirp, ramp, csv;
// steps counts periods), so its caller must say what that period is.
void require_period(const ScheduleContext& ctx) {
  if (!(std::isfinite(ctx.period_s) && ctx.period_s > 0.0))
    fail(ctx, "built without a control period (ScheduleContext::period_s is " +
                  shortest_repr(ctx.period_s) +
                  "): the caller building this schedule must set the period of the env it drives");
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// "1.5s" -> "1.5", "200ms" -> "0.2"; anything else unchanged (the reader then says what is wrong).
std::string seconds(const std::string& text) {
  for (const auto& [unit, scale] : {std::pair<const char*, double>{"ms", 1e-3}, {"s", 1.0}}) {
    if (!ends_with(text, unit)) continue;
    const std::string number = text.substr(0, text.size() - std::string(unit).size());
    char* end = nullptr;
    const double x = std::strtod(number.c_str(), &end);
    if (!number.empty() && end == number.c_str() + number.size()) return shortest_repr(x * scale);
    return text;
  }
  return text;
}

}  // namespace

namespace schedule_detail {

YAML::Node prepare(const ScheduleContext& ctx, const char* argument_key) {
  YAML::Node node =
      ctx.config && ctx.config.IsMap() ? YAML::Clone(ctx.config) : YAML::Node(YAML::NodeType::Map);
  if (!ctx.argument.empty()) {
    if (!argument_key)
      fail(ctx, "schedule '" + ctx.type + "' takes no argument (got '" + ctx.type + ":" +
                    ctx.argument + "')");
    if (node[argument_key])
      fail(ctx, "'" + std::string(argument_key) +
                    "' is given twice (as the argument after ':' and as a key)");
    node[argument_key] = ctx.argument;
  }
  for (auto kv : node) {
    const std::string key = kv.first.as<std::string>();
    if (ends_with(key, "_s") && kv.second.IsScalar()) kv.second = seconds(kv.second.Scalar());
  }
  return node;
}

}  // namespace schedule_detail

std::unique_ptr<Schedule> make_schedule(const std::string& spec, ScheduleContext ctx) {
  require_period(ctx);
  // name[:argument][,key=value]...
  const std::string text = trim(spec);
  // A YAML flow mapping given as text (the command line's way to write the mapping form).
  if (!text.empty() && text[0] == '{')
    return make_schedule(parse_yaml(text, ctx.file + ": key '" + ctx.key + "'"), ctx);
  const std::size_t name_end = text.find_first_of(":,");
  ctx.type = trim(text.substr(0, name_end));
  ctx.argument.clear();
  ctx.config = YAML::Node(YAML::NodeType::Map);
  std::size_t pos = name_end;
  if (pos != std::string::npos && text[pos] == ':') {
    const std::size_t end = text.find(',', pos + 1);
    ctx.argument = trim(text.substr(pos + 1, end == std::string::npos ? end : end - pos - 1));
    if (ctx.argument.empty()) fail(ctx, "'" + spec + "': nothing after ':'");
    pos = end;
  }
  while (pos != std::string::npos) {
    const std::size_t end = text.find(',', pos + 1);
    const std::string item = text.substr(pos + 1, end == std::string::npos ? end : end - pos - 1);
    const std::size_t eq = item.find('=');
    const std::string key = trim(item.substr(0, eq));
    if (eq == std::string::npos || key.empty())
      fail(ctx, "'" + spec + "': expected key=value after ',', got '" + item +
                    "' (grammar: name[:argument][,key=value]...)");
    if (ctx.config[key]) fail(ctx, "'" + spec + "': key '" + key + "' is given twice");
    ctx.config[key] = trim(item.substr(eq + 1));
    pos = end;
  }
  return ScheduleRegistry::instance().create(ctx.type, ctx.file + ": key '" + ctx.key + "'", ctx);
}

std::unique_ptr<Schedule> make_schedule(const YAML::Node& spec, ScheduleContext ctx) {
  require_period(ctx);
  if (!spec || spec.IsNull()) fail(ctx, "missing: a schedule name or a mapping with `type:`");
  if (spec.IsScalar()) return make_schedule(spec.Scalar(), std::move(ctx));
  if (!spec.IsMap())
    fail(ctx, "expected a schedule name (e.g. steps:5s) or a mapping with `type:`");
  const YAML::Node type = spec["type"];
  if (!type || !type.IsScalar())
    fail(ctx, "a schedule mapping needs `type:` (a registered schedule)");
  ctx.type = type.Scalar();
  ctx.argument.clear();
  ctx.config = YAML::Clone(spec);
  ctx.config.remove("type");
  return ScheduleRegistry::instance().create(ctx.type, ctx.file + ": key '" + ctx.key + ".type'",
                                             ctx);
}

}  // namespace valverl
