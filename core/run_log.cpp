#include "core/run_log.h"

#include <H5Cpp.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <map>
#include <stdexcept>

#include "core/version.h"

namespace valverl {

namespace {

constexpr hsize_t kChunk = 1024;

H5::DataSet make_column(H5::Group& g, const std::string& name) {
  const hsize_t dims[1] = {0}, maxdims[1] = {H5S_UNLIMITED}, chunk[1] = {kChunk};
  H5::DataSpace space(1, dims, maxdims);
  H5::DSetCreatPropList props;
  props.setChunk(1, chunk);
  return g.createDataSet(name, H5::PredType::NATIVE_DOUBLE, space, props);
}

void append(H5::DataSet& ds, const std::vector<double>& values) {
  if (values.empty()) return;
  H5::DataSpace space = ds.getSpace();
  hsize_t n[1];
  space.getSimpleExtentDims(n);
  const hsize_t grown[1] = {n[0] + values.size()};
  ds.extend(grown);
  H5::DataSpace file_space = ds.getSpace();
  const hsize_t start[1] = {n[0]}, count[1] = {values.size()};
  file_space.selectHyperslab(H5S_SELECT_SET, count, start);
  H5::DataSpace mem_space(1, count);
  ds.write(values.data(), H5::PredType::NATIVE_DOUBLE, mem_space, file_space);
}

void write_string_attribute(H5::H5Object& obj, const std::string& name, const std::string& value) {
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  if (obj.attrExists(name)) obj.removeAttr(name);
  H5::Attribute a = obj.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  a.write(type, value);
}

const char* const kStepColumns[] = {
    "episode", "t",    "time_s",      "reference",       "angle",
    "control", "cost", "plate_angle", "applied_control", "observed_angle"};
constexpr int kNumStepColumns = sizeof(kStepColumns) / sizeof(kStepColumns[0]);

}  // namespace

struct RunLog::Impl {
  std::string path;
  H5::H5File file;
  H5::Group steps_group, tables_group;
  std::vector<H5::DataSet> step_columns;
  std::vector<std::vector<double>> step_buffer = std::vector<std::vector<double>>(kNumStepColumns);
  // Channels 2.. of a multi-input env: their columns and buffers (RunMeta::more_controls).
  std::vector<H5::DataSet> control_columns;
  std::vector<std::vector<double>> control_buffer;
  struct Table {
    H5::Group group;
    std::vector<std::string> columns;
    std::vector<H5::DataSet> datasets;
  };
  std::map<std::string, Table> tables;

  void open_groups() {
    steps_group = file.openGroup("steps");
    tables_group = file.openGroup("tables");
    step_columns.clear();
    for (const char* c : kStepColumns) step_columns.push_back(steps_group.openDataSet(c));
    control_columns.clear();
    if (steps_group.attrExists("more_controls")) {
      H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
      std::string names;
      steps_group.openAttribute("more_controls").read(type, names);
      for (std::size_t start = 0; start < names.size();) {
        const std::size_t comma = std::min(names.find(',', start), names.size());
        control_columns.push_back(steps_group.openDataSet(names.substr(start, comma - start)));
        start = comma + 1;
      }
    }
    control_buffer.assign(control_columns.size(), {});
    for (hsize_t i = 0; i < tables_group.getNumObjs(); ++i) {
      const std::string name = tables_group.getObjnameByIdx(i);
      Table t;
      t.group = tables_group.openGroup(name);
      // Column order is kept in an attribute: HDF5 lists links alphabetically.
      H5::Attribute a = t.group.openAttribute("columns");
      H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
      std::string cols;
      a.read(type, cols);
      std::size_t start = 0;
      while (start <= cols.size()) {
        const std::size_t comma = cols.find(',', start);
        const std::string c = cols.substr(start, comma - start);
        if (!c.empty()) {
          t.columns.push_back(c);
          t.datasets.push_back(t.group.openDataSet(c));
        }
        if (comma == std::string::npos) break;
        start = comma + 1;
      }
      tables.emplace(name, std::move(t));
    }
  }

  Table& table(const std::string& name, const Row& row) {
    auto it = tables.find(name);
    if (it == tables.end()) {
      Table t;
      t.group = tables_group.createGroup(name);
      std::string cols;
      for (const auto& [col, v] : row) {
        t.columns.push_back(col);
        t.datasets.push_back(make_column(t.group, col));
        cols += (cols.empty() ? "" : ",") + col;
      }
      write_string_attribute(t.group, "columns", cols);
      it = tables.emplace(name, std::move(t)).first;
    }
    return it->second;
  }
};

RunLog::RunLog(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RunLog::RunLog(RunLog&&) noexcept = default;
RunLog& RunLog::operator=(RunLog&&) noexcept = default;
RunLog::~RunLog() {
  if (!impl_) return;
  try {
    flush();
    impl_->file.close();
  } catch (...) {
    // A destructor must not throw; what was flushed before stays readable.
  }
}

RunLog RunLog::create(const std::string& path, const RunMeta& meta) {
  H5::Exception::dontPrint();
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  try {
    impl->file = H5::H5File(path, H5F_ACC_TRUNC);
  } catch (const H5::Exception& e) {
    throw std::runtime_error(path + ": cannot create the HDF5 run file (" + e.getDetailMsg() + ")");
  }
  write_string_attribute(impl->file, "valverl_version", kVersion);
  write_string_attribute(impl->file, "git_describe", git_describe());
  write_string_attribute(impl->file, "seed", std::to_string(meta.seed));
  write_string_attribute(impl->file, "command", meta.command);
  const std::time_t now = std::time(nullptr);
  char stamp[64];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  write_string_attribute(impl->file, "created", stamp);
  H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  H5::DataSet config = impl->file.createDataSet("config", type, H5::DataSpace(H5S_SCALAR));
  config.write(meta.config_yaml, type);
  H5::Group steps = impl->file.createGroup("steps");
  for (const char* c : kStepColumns) make_column(steps, c);
  std::string names;  // in channel order, kept in an attribute: HDF5 lists links alphabetically
  for (const auto& name : meta.more_controls) {
    make_column(steps, name);
    names += (names.empty() ? "" : ",") + name;
  }
  if (!names.empty()) write_string_attribute(steps, "more_controls", names);
  impl->file.createGroup("tables");
  impl->open_groups();
  impl->file.flush(H5F_SCOPE_GLOBAL);
  return RunLog(std::move(impl));
}

RunLog RunLog::open_append(const std::string& path) {
  H5::Exception::dontPrint();
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  try {
    impl->file = H5::H5File(path, H5F_ACC_RDWR);
    impl->open_groups();
  } catch (const H5::Exception& e) {
    throw std::runtime_error(path + ": cannot open the run file for appending (" +
                             e.getDetailMsg() + ")");
  }
  return RunLog(std::move(impl));
}

void RunLog::record_step(double episode, const StepRecord& s) {
  const double values[kNumStepColumns] = {
      episode,   s.t,    s.time_s,      s.reference,       s.angle,
      s.control, s.cost, s.plate_angle, s.applied_control, s.observed_angle};
  // A step of other channels than the run's columns is refused whole (no column a row short).
  const int more = static_cast<int>(impl_->control_buffer.size());
  if ((s.controls && s.controls->size() != more + 1) || (more > 0 && !s.controls))
    throw std::logic_error("run log: a step of " +
                           std::to_string(s.controls ? s.controls->size() : 1) +
                           " control channels in a run of " + std::to_string(more + 1));
  for (int i = 0; i < kNumStepColumns; ++i) impl_->step_buffer[i].push_back(values[i]);
  for (int k = 0; k < more; ++k) impl_->control_buffer[k].push_back((*s.controls)[k + 1]);
}

void RunLog::end_episode(const Row& summary) {
  for (int i = 0; i < kNumStepColumns; ++i) {
    append(impl_->step_columns[i], impl_->step_buffer[i]);
    impl_->step_buffer[i].clear();
  }
  for (std::size_t k = 0; k < impl_->control_columns.size(); ++k) {
    append(impl_->control_columns[k], impl_->control_buffer[k]);
    impl_->control_buffer[k].clear();
  }
  if (!summary.empty()) append_row("episodes", summary);
  flush();
}

void RunLog::append_row(const std::string& name, const Row& row) {
  Impl::Table& t = impl_->table(name, row);
  if (row.size() != t.columns.size())
    throw std::logic_error("run log table '" + name + "': row has a different set of columns");
  for (std::size_t i = 0; i < row.size(); ++i) {
    if (row[i].first != t.columns[i])
      throw std::logic_error("run log table '" + name + "': column '" + row[i].first + "' where '" +
                             t.columns[i] + "' was expected");
    append(t.datasets[i], {row[i].second});
  }
}

void RunLog::flush() { impl_->file.flush(H5F_SCOPE_GLOBAL); }

int64_t RunLog::rows(const std::string& name) const {
  auto it = impl_->tables.find(name);
  if (it == impl_->tables.end() || it->second.datasets.empty()) return 0;
  hsize_t n[1];
  it->second.datasets[0].getSpace().getSimpleExtentDims(n);
  return static_cast<int64_t>(n[0]);
}

void RunLog::truncate(const std::string& name, int64_t n) {
  auto it = impl_->tables.find(name);
  if (it == impl_->tables.end()) return;
  for (auto& ds : it->second.datasets) {
    hsize_t cur[1];
    ds.getSpace().getSimpleExtentDims(cur);
    const hsize_t to[1] = {std::min<hsize_t>(cur[0], static_cast<hsize_t>(n))};
    ds.extend(to);
  }
  if (name == "episodes") {
    // Steps of episodes past the cut go too: find the first step row of episode >= n.
    std::vector<double> ep = read_column(impl_->path, "steps/episode");
    hsize_t keep = 0;
    while (keep < ep.size() && ep[keep] < static_cast<double>(n)) ++keep;
    const hsize_t to[1] = {keep};
    for (auto& ds : impl_->step_columns) ds.extend(to);
  }
}

void RunLog::set_attribute(const std::string& name, const std::string& value) {
  write_string_attribute(impl_->file, name, value);
}

const std::string& RunLog::path() const { return impl_->path; }

std::vector<double> read_column(const std::string& path, const std::string& dataset) {
  H5::Exception::dontPrint();
  try {
    H5::H5File f(path, H5F_ACC_RDONLY);
    H5::DataSet ds = f.openDataSet(dataset);
    hsize_t n[1];
    ds.getSpace().getSimpleExtentDims(n);
    std::vector<double> out(n[0]);
    if (n[0]) ds.read(out.data(), H5::PredType::NATIVE_DOUBLE);
    return out;
  } catch (const H5::Exception& e) {
    throw std::runtime_error(path + ": cannot read dataset '" + dataset + "' (" + e.getDetailMsg() +
                             ")");
  }
}

std::string read_string_dataset(const std::string& path, const std::string& dataset) {
  H5::Exception::dontPrint();
  try {
    H5::H5File f(path, H5F_ACC_RDONLY);
    H5::DataSet ds = f.openDataSet(dataset);
    std::string s;
    ds.read(s, ds.getStrType());
    return s;
  } catch (const H5::Exception& e) {
    throw std::runtime_error(path + ": cannot read '" + dataset + "' (" + e.getDetailMsg() + ")");
  }
}

std::string read_attribute(const std::string& path, const std::string& name) {
  H5::Exception::dontPrint();
  try {
    H5::H5File f(path, H5F_ACC_RDONLY);
    H5::Attribute a = f.openAttribute(name);
    std::string s;
    a.read(a.getStrType(), s);
    return s;
  } catch (const H5::Exception& e) {
    throw std::runtime_error(path + ": cannot read attribute '" + name + "' (" + e.getDetailMsg() +
                             ")");
  }
}

}  // namespace valverl
