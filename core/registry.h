// Name -> factory registries for plug-ins (agents, guide controllers, environments).
//
// A plug-in registers itself with one line in its own source file:
//
//   VALVERL_REGISTER(GuideRegistry, "pi", [](const GuideContext& c) { return make_pi(c); });
//
// Libraries holding registrations are linked whole-archive (see core/CMakeLists.txt), so
// the linker cannot drop a registration no code refers to.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/config.h"

namespace valverl {

template <class Base, class... Args>
class Registry {
 public:
  using Factory = std::function<std::unique_ptr<Base>(Args...)>;

  // `kind` names what is registered in error messages ("agent", "guide", "env").
  static Registry& instance();

  bool add(const std::string& name, Factory factory) {
    factories_[name] = std::move(factory);
    return true;
  }

  bool contains(const std::string& name) const { return factories_.count(name) > 0; }

  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& kv : factories_) out.push_back(kv.first);
    return out;
  }

  // `where` says which file and key asked for the name, for the error message.
  std::unique_ptr<Base> create(const std::string& name, const std::string& where,
                               Args... args) const {
    auto it = factories_.find(name);
    if (it == factories_.end()) {
      std::string known;
      for (const auto& kv : factories_) known += (known.empty() ? "" : ", ") + kv.first;
      throw ConfigError(where + ": unknown " + Base::kKind + " '" + name +
                        "' (registered: " + known + ")");
    }
    return it->second(std::forward<Args>(args)...);
  }

 private:
  std::map<std::string, Factory> factories_;
};

template <class Base, class... Args>
Registry<Base, Args...>& Registry<Base, Args...>::instance() {
  static Registry registry;
  return registry;
}

#define VALVERL_CONCAT_INNER(a, b) a##b
#define VALVERL_CONCAT(a, b) VALVERL_CONCAT_INNER(a, b)
#define VALVERL_REGISTER(RegistryType, name, ...)                                      \
  static const bool VALVERL_CONCAT(valverl_registered_, __LINE__) [[maybe_unused]] = \
      RegistryType::instance().add(name, __VA_ARGS__)

}  // namespace valverl
