// valverl._core: the C++ side of the Python module (python/valverl/ is the rest).
//
// Thin over the public headers: an env is built by make_env() from the YAML section the
// CLI would build it from, stepped by Env::step(), scored by EvalTally; a guide is
// make_guide(), a policy load_agent(), training the `train` command itself. Gymnasium's
// conventions (reset(seed) -> (obs, info), step -> five-tuple, next-step autoreset in the
// vector env) are kept here so that one step is one call into C++.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "agents/guides/guide.h"
#include "agents/runtime.h"
#include "cli/command.h"
#include "core/agent.h"
#include "core/config.h"
#include "core/env.h"
#include "core/evaluation.h"
#include "core/trainer.h"
#include "envs/embedded_valves.h"
#include "envs/valve_backend.h"

namespace py = pybind11;

namespace valverl {
namespace {

PyObject* g_config_error = nullptr;   // valverl.ConfigError(ValueError)
PyObject* g_unknown_error = nullptr;  // valverl.UnknownNameError(ConfigError, KeyError)
PyObject* g_backend_error = nullptr;  // valverl.BackendError(RuntimeError)

std::string join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

// What valverl.make(name_or_file, **keys) builds, as the CLI would: a registered env type
// ("valve", "arx", ...), an embedded valve ("valve1", ...), an experiment file (its `env:`
// section, as `--env FILE`), a valve parameter file (as `--valve FILE`) or a bare env
// section. `overrides` are key=value assignments (--set). A tracking schedule given without
// episode_steps runs 400 steps, as `valverl eval --schedule` does.
struct EnvSource {
  YAML::Node node{YAML::NodeType::Map};
  std::string file = "valverl.make";
  std::string key;
};

EnvSource env_source(const std::string& name, const std::vector<std::string>& overrides) {
  EnvSource s;
  bool steps_given = false;
  if (EnvRegistry::instance().contains(name)) {
    s.node["type"] = name;
  } else if (embedded_valves().count(name)) {
    s.node["valve"] = name;
  } else if (std::filesystem::is_regular_file(name)) {
    const YAML::Node file = load_yaml_file(name);
    s.file = name;
    if (file["env"]) {
      s.node = YAML::Clone(file["env"]);
      s.key = "env";
    } else if (file["plant"]) {
      s.node["valve"] = name;
      s.file = "valverl.make";
    } else {
      s.node = YAML::Clone(file);
    }
    steps_given = bool(s.node["episode_steps"]);
  } else {
    std::vector<std::string> valves;
    for (const auto& kv : embedded_valves()) valves.push_back(kv.first);
    throw ConfigError("valverl.make: unknown env '" + name +
                      "' (registered: " + join(EnvRegistry::instance().names()) +
                      "; valves: " + join(valves) + "; or an experiment, env or valve YAML file)");
  }
  for (const auto& a : overrides) steps_given |= a.rfind("episode_steps=", 0) == 0;
  apply_overrides(s.node, overrides);
  const std::string type = s.node["type"] ? s.node["type"].as<std::string>() : "valve";
  if ((type == "valve" || type == "hardware") && !steps_given && s.node["schedule"] &&
      s.node["schedule"].as<std::string>() != "random")
    s.node["episode_steps"] = 400;
  return s;
}

// One env and its episode's state, Gymnasium's way.
class PyEnv {
 public:
  PyEnv(const std::string& name, const std::vector<std::string>& overrides, bool float64)
      : float64_(float64) {
    const EnvSource s = env_source(name, overrides);
    env_ = make_env(EnvContext{s.node, s.file, s.key});
    spec_ = env_->spec();
    obs_size_ = spec_.observation_size();
  }

  const EnvSpec& spec() const { return spec_; }
  int obs_size() const { return obs_size_; }
  bool float64() const { return float64_; }
  std::string resolved_config() const { return yaml_to_string(env_->resolved_config()); }

  py::array observation_array(const Observation& x) const {
    if (float64_) {
      py::array_t<double> a(obs_size_);
      std::copy(x.begin(), x.end(), a.mutable_data());
      return std::move(a);
    }
    py::array_t<float> a(obs_size_);
    float* p = a.mutable_data();
    for (int k = 0; k < obs_size_; ++k) p[k] = static_cast<float>(x[k]);
    return std::move(a);
  }

  // reset(seed=None) -> (obs, info): a seed restarts the env's streams (as `eval --seed`),
  // none continues them (the next of `eval --episodes N`'s episodes).
  Observation reset_raw(std::optional<uint64_t> seed) {
    Observation x = env_->reset(seed);
    done_ = false;
    started_ = true;
    steps_ = 0;
    return x;
  }

  // The env's own result, valid until the next step or reset of this env.
  const StepResult& step_raw(const Action& u) {
    if (!started_) throw std::runtime_error("step() before reset(): call reset() first");
    if (done_)
      throw std::runtime_error("step() after the episode ended (" + std::string(end_reason_) +
                               " at step " + std::to_string(steps_) +
                               "): call reset() to start the next one");
    const StepResult& r = env_->step(u);
    ++steps_;
    if (r.terminated || r.truncated) {
      done_ = true;
      end_reason_ = r.terminated ? "terminated" : "truncated";
    }
    return r;
  }

  // The action an argument names: a float (a single-input env), or an array or sequence of
  // the env's action size (shape (n,), or () for n = 1: Gymnasium's Box). NaN or infinity is
  // refused (the env would apply control_min).
  Action control_of(py::handle action) const { return control_from(action, spec_); }

  static Action control_from(py::handle action, const EnvSpec& spec) {
    const int n = spec.action_size();
    // Built only for a message: a step that succeeds makes no string.
    const auto want = [&] {
      return n == 1 ? "shape (1,) (the control in " + range(spec) + ")"
                    : "shape (" + std::to_string(n) +
                          ",) (one control per channel: " + channel_names(spec) + ")";
    };
    Action u;
    if (PyFloat_Check(action.ptr()) && n == 1) {
      u = PyFloat_AS_DOUBLE(action.ptr());
    } else if (py::isinstance<py::array>(action)) {
      const auto a = py::reinterpret_borrow<py::array>(action);
      if (a.size() != n || a.ndim() > 1 || (a.ndim() == 0 && n != 1))
        throw py::value_error("action: expected " + want() + ", got shape " + shape_text(a));
      u.resize(n);
      if (a.dtype().is(py::dtype::of<double>()))
        for (int k = 0; k < n; ++k) u[k] = static_cast<const double*>(a.data())[k];
      else if (a.dtype().is(py::dtype::of<float>()))
        for (int k = 0; k < n; ++k) u[k] = static_cast<const float*>(a.data())[k];
      else {
        const auto d = py::array_t<double, py::array::forcecast>::ensure(a);
        for (int k = 0; k < n; ++k) u[k] = d.data()[k];
      }
    } else if (PyNumber_Check(action.ptr()) && !PyBool_Check(action.ptr()) &&
               !PySequence_Check(action.ptr())) {
      // An int or a numpy scalar (np.float32(0.3)): its float value.
      const double v = PyFloat_AsDouble(action.ptr());
      if (v == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        throw py::value_error("action: " + std::string(py::str(action)) +
                              " is not a control (range " + range(spec) + ")");
      }
      if (n != 1)
        throw py::value_error("action: expected " + want() + ", got the number " +
                              std::string(py::str(action)));
      u = v;
    } else if (PySequence_Check(action.ptr()) && !PyUnicode_Check(action.ptr()) &&
               !PyBytes_Check(action.ptr())) {
      const auto a = py::array_t<double, py::array::forcecast>::ensure(action);
      if (!a || a.size() != n || a.ndim() > 1)
        throw py::value_error("action: expected " + want() + ", got " +
                              std::string(py::str(action)));
      u.assign(a.data(), a.data() + n);
    } else {
      throw py::value_error(
          "action: expected " + std::string(n == 1 ? "a float or an array of " : "an array of ") +
          want() + ", got " + std::string(py::str(py::type::of(action).attr("__name__"))));
    }
    for (int k = 0; k < n; ++k)
      if (!std::isfinite(u[k]))
        throw py::value_error(
            "action: " + shortest_repr(u[k]) + " is not a finite control (" +
            (n == 1 ? "range " + range(spec) : "channel " + spec.actions[k].name) + ")");
    return u;
  }

  static std::string channel_names(const EnvSpec& spec) {
    std::string s;
    for (const auto& c : spec.actions)
      s += (s.empty() ? "" : ", ") + c.name + " in [" + shortest_repr(c.range.min) + ", " +
           shortest_repr(c.range.max) + "]";
    return s;
  }

  static std::string range(const EnvSpec& spec) {
    return "[" + shortest_repr(spec.control.min) + ", " + shortest_repr(spec.control.max) + "]";
  }
  static std::string shape_text(const py::array& a) {
    std::string s = "(";
    for (py::ssize_t d = 0; d < a.ndim(); ++d)
      s += std::to_string(a.shape(d)) + (a.ndim() == 1 ? "," : d + 1 < a.ndim() ? ", " : "");
    return s + ")";
  }

 private:
  std::unique_ptr<Env> env_;
  EnvSpec spec_;
  int obs_size_ = 0;
  bool float64_ = false;
  bool started_ = false, done_ = false;
  const char* end_reason_ = "";
  int steps_ = 0;
};

// Keys of the step's info dict, made once.
struct InfoKeys {
  py::str reference{"reference"}, angle{"angle"}, error{"error"}, clamped{"clamped"},
      control{"control"}, step{"step"};
};
const InfoKeys& keys() {
  static const InfoKeys* k = new InfoKeys();  // never destroyed: outlives the interpreter
  return *k;
}

py::dict step_info(const StepInfo& i) {
  const InfoKeys& k = keys();
  py::dict d;
  d[k.reference] = i.reference;
  d[k.angle] = i.true_output;
  // The error evaluate() squares for the MSE: the sensor's reading, not the observed one.
  d[k.error] = i.output - i.reference;
  d[k.clamped] = i.clamped;
  if (i.control.size() == 1) {
    d[k.control] = i.control[0];
  } else {
    py::array_t<double> c(i.control.size());
    std::copy(i.control.begin(), i.control.end(), c.mutable_data());
    d[k.control] = c;
  }
  d[k.step] = i.step;
  return d;
}

py::tuple env_step(PyEnv& e, py::handle action) {
  const StepResult& r = e.step_raw(e.control_of(action));
  return py::make_tuple(e.observation_array(r.observation), -r.cost, r.terminated, r.truncated,
                        step_info(r.info));
}

py::tuple env_reset(PyEnv& e, std::optional<uint64_t> seed) {
  return py::make_tuple(e.observation_array(e.reset_raw(seed)), py::dict());
}

// num_envs envs stepped in one call, Gymnasium 1.x's next-step autoreset: the step after an
// env's episode ended resets it (its action ignored, reward 0, neither flag set) and
// returns the new episode's first observation. Env i's resets after reset(seed=S) continue
// its own streams from S + i, so env i runs `valverl eval --seed S+i`'s episodes.
class PyVecEnv {
 public:
  PyVecEnv(const std::string& name, int num_envs, const std::vector<std::string>& overrides,
           bool float64) {
    if (num_envs < 1)
      throw py::value_error("num_envs: value " + std::to_string(num_envs) +
                            " is out of range [1, inf)");
    // A bench has one valve: N envs on its port would interleave their commands to it.
    const EnvSource s = env_source(name, overrides);
    if (num_envs > 1 && s.node["type"] && s.node["type"].as<std::string>() == "hardware")
      throw py::value_error("num_envs: value " + std::to_string(num_envs) +
                            " for the hardware env, which drives one real valve: use 1");
    for (int i = 0; i < num_envs; ++i)
      envs_.push_back(std::make_unique<PyEnv>(name, overrides, float64));
    obs_size_ = envs_[0]->obs_size();
    float64_ = float64;
    autoreset_.assign(num_envs, 0);
    obs_.resize(static_cast<std::size_t>(num_envs) * obs_size_);
  }

  int num_envs() const { return static_cast<int>(envs_.size()); }
  PyEnv& env(int i) { return *envs_.at(i); }

  py::tuple reset(const std::vector<std::optional<uint64_t>>& seeds) {
    {
      py::gil_scoped_release nogil;
      for (int i = 0; i < num_envs(); ++i) {
        const Observation x = envs_[i]->reset_raw(seeds[i]);
        std::copy(x.begin(), x.end(), obs_.begin() + std::ptrdiff_t(i) * obs_size_);
        autoreset_[i] = 0;
      }
    }
    return py::make_tuple(obs_array(), py::dict());
  }

  py::tuple step(py::handle actions) {
    const int n = num_envs();
    const int d = envs_[0]->spec().action_size();
    const auto a = py::array_t<double, py::array::forcecast>::ensure(actions);
    if (!a || !((a.ndim() == 1 && d == 1) || (a.ndim() == 2 && a.shape(1) == d)) || a.shape(0) != n)
      throw py::value_error("actions: expected shape (" + std::to_string(n) + ", " +
                            std::to_string(d) + ")" +
                            (d == 1 ? " or (" + std::to_string(n) + ",)" : std::string()) +
                            ", got " + (a ? PyEnv::shape_text(a) : std::string("no array")));
    const double* u = a.data();  // row-major: env i's channels at u[i * d]
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < d; ++k)
        if (!autoreset_[i] && !std::isfinite(u[i * d + k]))
          throw py::value_error("actions[" + std::to_string(i) +
                                "]: " + shortest_repr(u[i * d + k]) + " is not a finite control (" +
                                (d == 1 ? "range " + PyEnv::range(envs_[0]->spec())
                                        : "channel " + envs_[0]->spec().actions[k].name) +
                                ")");
    py::array_t<double> reward(n), reference(n), angle(n), error(n), control(n);
    py::array_t<bool> terminated(n), truncated(n), clamped(n);
    double *rw = reward.mutable_data(), *ref = reference.mutable_data(),
           *ang = angle.mutable_data(), *err = error.mutable_data(), *ctl = control.mutable_data();
    bool *te = terminated.mutable_data(), *tr = truncated.mutable_data(),
         *cl = clamped.mutable_data();
    {
      py::gil_scoped_release nogil;
      for (int i = 0; i < n; ++i) {
        double* x = obs_.data() + std::ptrdiff_t(i) * obs_size_;
        if (autoreset_[i]) {
          const Observation o = envs_[i]->reset_raw(std::nullopt);
          std::copy(o.begin(), o.end(), x);
          autoreset_[i] = 0;
          rw[i] = 0.0;
          te[i] = tr[i] = cl[i] = false;
          ref[i] = ang[i] = err[i] = ctl[i] = std::nan("");
          continue;
        }
        Action ui;
        ui.assign(u + i * d, u + (i + 1) * d);
        const StepResult& r = envs_[i]->step_raw(ui);
        std::copy(r.observation.begin(), r.observation.end(), x);
        rw[i] = -r.cost;
        te[i] = r.terminated;
        tr[i] = r.truncated;
        cl[i] = r.info.clamped;
        ref[i] = r.info.reference;
        ang[i] = r.info.true_output;
        err[i] = r.info.output - r.info.reference;
        ctl[i] = r.info.control[0];  // the first channel's (info["control"])
        autoreset_[i] = r.terminated || r.truncated;
      }
    }
    py::dict info;
    py::array_t<bool> stepped(n);
    for (int i = 0; i < n; ++i) stepped.mutable_data()[i] = !std::isnan(ref[i]);
    const InfoKeys& k = keys();
    info[k.reference] = reference;
    info[k.angle] = angle;
    info[k.error] = error;
    info[k.clamped] = clamped;
    info[k.control] = control;
    // Gymnasium's mask per key: which envs the entry holds (not those that were reset).
    for (const char* key : {"_reference", "_angle", "_error", "_clamped", "_control"})
      info[key] = stepped;
    return py::make_tuple(obs_array(), reward, terminated, truncated, info);
  }

 private:
  py::array obs_array() const {
    const py::ssize_t n = num_envs(), d = obs_size_;
    if (float64_) {
      py::array_t<double> out({n, d});
      std::copy(obs_.begin(), obs_.end(), out.mutable_data());
      return std::move(out);
    }
    py::array_t<float> out({n, d});
    float* p = out.mutable_data();
    for (std::size_t k = 0; k < obs_.size(); ++k) p[k] = static_cast<float>(obs_[k]);
    return std::move(out);
  }

  std::vector<std::unique_ptr<PyEnv>> envs_;
  std::vector<double> obs_;
  std::vector<char> autoreset_;
  int obs_size_ = 0;
  bool float64_ = false;
};

// Rows of observations (a 1-D observation or an (n, size) batch) as doubles; out: the
// actions, shape (width,) or (n, width), width the env's action size.
template <class F>
py::array act_rows(py::handle obs, int size, int width, F&& control) {
  const auto x = py::array_t<double, py::array::forcecast>::ensure(obs);
  if (!x || x.ndim() < 1 || x.ndim() > 2 || x.shape(x.ndim() - 1) != size)
    throw py::value_error("observation: expected shape (" + std::to_string(size) + ",) or (n, " +
                          std::to_string(size) + "), got " +
                          (x ? PyEnv::shape_text(x) : std::string("no array")));
  const py::ssize_t n = x.ndim() == 1 ? 1 : x.shape(0);
  py::array_t<double> out(x.ndim() == 1 ? std::vector<py::ssize_t>{width}
                                        : std::vector<py::ssize_t>{n, width});
  Observation row(size);
  for (py::ssize_t i = 0; i < n; ++i) {
    std::copy(x.data() + i * size, x.data() + (i + 1) * size, row.begin());
    const Action u = control(row);
    std::copy(u.begin(), u.end(), out.mutable_data() + i * width);
  }
  return std::move(out);
}

struct PyGuide {
  std::unique_ptr<Guide> guide;
  EnvSpec spec;
};

struct PyPolicy {
  std::shared_ptr<Agent> agent;
  EnvSpec spec;
};

py::dict spec_dict(const EnvSpec& s) {
  py::dict d;
  d["name"] = s.name;
  d["observation_names"] = s.observation_names;
  d["control_min"] = s.control.min;
  d["control_max"] = s.control.max;
  py::list channels;
  for (const auto& c : s.actions) {
    py::dict ch;
    ch["name"] = c.name;
    ch["min"] = c.range.min;
    ch["max"] = c.range.max;
    channels.append(ch);
  }
  d["actions"] = channels;
  d["period_s"] = s.period_s;
  d["max_episode_steps"] = s.max_episode_steps;
  d["metadata"] = s.metadata;
  return d;
}

YAML::Node guide_node(const std::string& name, const std::vector<std::string>& overrides) {
  YAML::Node node(YAML::NodeType::Map);
  node["type"] = name;
  apply_overrides(node, overrides);
  return node;
}

// Runs `valverl ARGS...` in this process (the command's code path; its errors raise).
int run_cli(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const auto it = commands().find(args.at(0));
  if (it == commands().end()) throw ConfigError("valverl: unknown command '" + args[0] + "'");
  py::gil_scoped_release nogil;
  return it->second.run(static_cast<int>(args.size()), argv.data());
}

PyObject* new_exception(py::module_& m, const char* name, py::tuple bases, const char* doc) {
  py::dict d;
  d["__doc__"] = doc;
  // KeyError's str() would quote the message: keep the CLI's text as it is.
  d["__str__"] = py::module_::import("builtins").attr("BaseException").attr("__str__");
  const std::string qualified = std::string("valverl.") + name;
  PyObject* e = PyErr_NewException(qualified.c_str(), bases.ptr(), d.ptr());
  if (!e) throw py::error_already_set();
  m.attr(name) = py::handle(e);
  return e;
}

}  // namespace
}  // namespace valverl

PYBIND11_MODULE(_core, m) {
  using namespace valverl;
  m.doc() = "valverl's C++ core (envs, guides, policies, training); use the valverl package";

  g_config_error = new_exception(m, "ConfigError", py::make_tuple(py::handle(PyExc_ValueError)),
                                 "A bad configuration value (the CLI's message).");
  g_unknown_error = new_exception(
      m, "UnknownNameError", py::make_tuple(py::handle(g_config_error), py::handle(PyExc_KeyError)),
      "An unknown env, guide, agent or key (the CLI's message, with the registered names).");
  g_backend_error = new_exception(m, "BackendError", py::make_tuple(py::handle(PyExc_RuntimeError)),
                                  "The valve backend failed; reset() starts a new episode.");
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const ConfigError& e) {
      const std::string what = e.what();
      const bool unknown = what.find("unknown ") != std::string::npos;
      PyErr_SetString(unknown ? g_unknown_error : g_config_error, e.what());
    } catch (const BackendError& e) {
      PyErr_SetString(g_backend_error, e.what());
    }
  });

  m.def("env_types", [] { return EnvRegistry::instance().names(); });
  m.def("guide_types", [] { return GuideRegistry::instance().names(); });
  m.def("valves", [] {
    std::vector<std::string> out;
    for (const auto& kv : embedded_valves()) out.push_back(kv.first);
    return out;
  });

  py::class_<PyEnv>(m, "Env")
      .def(py::init<const std::string&, const std::vector<std::string>&, bool>(), py::arg("name"),
           py::arg("overrides"), py::arg("float64") = false)
      .def("reset", &env_reset, py::arg("seed") = py::none())
      .def("step", &env_step, py::arg("action"))
      .def_property_readonly("spec", [](const PyEnv& e) { return spec_dict(e.spec()); })
      .def_property_readonly("float64", &PyEnv::float64)
      .def("resolved_config", &PyEnv::resolved_config);

  py::class_<PyVecEnv>(m, "VecEnv")
      .def(py::init<const std::string&, int, const std::vector<std::string>&, bool>(),
           py::arg("name"), py::arg("num_envs"), py::arg("overrides"), py::arg("float64") = false)
      .def_property_readonly("num_envs", &PyVecEnv::num_envs)
      .def("reset", &PyVecEnv::reset, py::arg("seeds"))
      .def("step", &PyVecEnv::step, py::arg("actions"))
      .def_property_readonly("spec", [](PyVecEnv& v) { return spec_dict(v.env(0).spec()); })
      .def("resolved_config", [](PyVecEnv& v) { return v.env(0).resolved_config(); })
      .def(
          "env", [](PyVecEnv& v, int i) -> PyEnv& { return v.env(i); },
          py::return_value_policy::reference_internal, py::arg("index"));

  // The paper's metric exactly as evaluate() sums it (core/evaluation.h).
  py::class_<EvalTally>(m, "EvalTally")
      .def(py::init<>())
      .def("add_episode", &EvalTally::add_episode, py::arg("sum_sq"), py::arg("sum_cost"),
           py::arg("steps"))
      .def("result", [](const EvalTally& t) {
        const EvalResult r = t.result();
        py::dict d;
        d["mse"] = r.mse;
        d["l2"] = r.l2;
        d["mean_cost"] = r.mean_cost;
        d["episodes"] = r.episodes;
        d["steps"] = r.steps;
        return d;
      });

  py::class_<PyGuide>(m, "Guide")
      .def(py::init(
               [](const std::string& name, const std::vector<std::string>& overrides, PyEnv& env) {
                 auto g = std::make_unique<PyGuide>();
                 g->spec = env.spec();
                 g->guide = make_guide({guide_node(name, overrides), "valverl.guide", "", g->spec});
                 return g;
               }),
           py::arg("name"), py::arg("overrides"), py::arg("env"))
      .def("__call__",
           [](const PyGuide& g, py::handle obs) {
             return act_rows(obs, g.spec.observation_size(), g.spec.action_size(),
                             [&](const Observation& x) { return g.guide->control_action(x); });
           })
      .def("describe", [](const PyGuide& g) { return g.guide->describe(); });

  py::class_<PyPolicy>(m, "Policy")
      .def(py::init([](const std::string& run_dir) {
             use_single_thread();
             auto p = std::make_unique<PyPolicy>();
             p->agent = load_agent(run_dir, &p->spec);
             return p;
           }),
           py::arg("run_dir"))
      .def("__call__",
           [](const PyPolicy& p, py::handle obs) {
             return act_rows(obs, p.spec.observation_size(), p.spec.action_size(),
                             [&](const Observation& x) { return p.agent->act(x, false); });
           })
      .def_property_readonly("spec", [](const PyPolicy& p) { return spec_dict(p.spec); })
      .def("describe", [](const PyPolicy& p) { return p.agent->describe(); });

  m.def("run_cli", &run_cli, py::arg("args"),
        "Runs `valverl ARGS...` in this process and returns its exit code.");
}
