// The valve fit (envs/fitting.h) on logs of simulated valves written as real HDF5 run logs:
// the replay reproduces a noise-free valve, the fit recovers moved parameters and beats the
// base valve on logs it did not see, and bad logs are refused with the file named.
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/config.h"
#include "envs/fitting.h"
#include "envs/procedures.h"
#include "envs/simulated_valve.h"
#include "tests/common/error_message.h"
#include "tests/common/moved_valve.h"
#include "tests/common/run_cli.h"

namespace valverl {
namespace {
namespace fs = std::filesystem;

class FitTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("valverl_fit_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // The paper's two open-loop experiments on `v`, recorded whole as `valverl identify` and
  // `valverl hysteresis` do.
  std::string prbs_log(const ValveParams& v, uint64_t seed, const std::string& name,
                       double centre = 0.16) {
    SimulatedValve sim(v);
    RecordingValve rec(sim);
    IdentificationConfig id;
    id.centre = centre;
    RunLog log = RunLog::create(path(name), {"command: identify\n", seed, "test"});
    mark_valve_log(log, "prbs", id.rest_samples + id.settle_samples);
    Rng rng(seed);
    run_identification(rec, rng, id);
    write_log_episode(log, 0, rec.take(), kFitPeriod, {});
    return path(name);
  }
  std::string staircase_log(const ValveParams& v, uint64_t seed, const std::string& name,
                            int repeats = 2) {
    SimulatedValve sim(v);
    RecordingValve rec(sim);
    StaircaseConfig c;
    c.pwm_max = std::min(v.control_max, v.paper.pwm_max + 0.1);
    c.repeats = 1;
    c.hold_samples = 20;
    RunLog log = RunLog::create(path(name), {"command: hysteresis\n", seed, "test"});
    mark_valve_log(log, "staircase", 0);
    Rng rng(seed);
    for (int r = 0; r < repeats; ++r) {
      run_staircase(rec, rng, c);
      write_log_episode(log, r, rec.take(), kFitPeriod, {});
    }
    return path(name);
  }

  // The fit of one PRBS (seed 11) and one staircase (seed 12) of `truth`, from `base`, with the
  // small budget the fit tests share; `bootstrap` refits for the uncertainties (0: none).
  FitResult fit_short_logs(const ValveParams& base, const ValveParams& truth, int bootstrap) {
    const std::vector<ValveLog> logs = {read_valve_log(prbs_log(truth, 11, "p1.h5")),
                                        read_valve_log(staircase_log(truth, 12, "s1.h5"))};
    FitOptions o;
    o.starts = 2;
    o.max_evals = 1500;
    o.noise_seeds = 4;
    o.bootstrap = bootstrap;
    return fit_valve(logs, base, o);
  }

  fs::path dir_;
};

ValveParams noise_free(ValveParams v) {
  v.plant.friction_trial_std = v.plant.friction_walk_std = 0.0;
  v.plant.winding_temp_spread = 0.0;
  v.plant.sensor_noise = 0.0;
  return v;
}

TEST_F(FitTest, ReplayReproducesANoiseFreeValveFromItsLog) {
  const ValveParams v = noise_free(load_valve("valve1"));
  const ValveLog prbs = read_valve_log(prbs_log(v, 1, "prbs.h5"));
  const ValveLog stair = read_valve_log(staircase_log(v, 1, "stair.h5"));
  EXPECT_EQ(prbs.experiment, "prbs");
  EXPECT_EQ(prbs.prbs_start, 60);
  ASSERT_EQ(prbs.episodes.size(), 1u);
  ASSERT_EQ(stair.episodes.size(), 2u);
  for (const ValveLog* l : {&prbs, &stair})
    for (const auto& ep : l->episodes) {
      // Only the sensor's 10-bit quantisation is left (half a level is 0.0005).
      EXPECT_LT(rmse(replay_mean(v.plant, ep), ep.angle), 0.0006) << l->path;
    }
  // A replay that differs from the valve does not match: the comparison can fail.
  ValveParams other = v;
  other.plant.latency_s *= 1.3;
  EXPECT_GT(rmse(replay_mean(other.plant, prbs.episodes[0]), prbs.episodes[0].angle), 0.0015);
}

TEST_F(FitTest, FitRecoversAMovedValveAndValidatesOnOtherSeeds) {
  const ValveParams base = load_valve("valve1");
  const ValveParams truth = testing::moved_valve(base);
  const FitResult fit = fit_short_logs(base, truth, 0);
  EXPECT_LT(fit.cost, 0.25 * fit.cost_base);
  int identified = 0;
  for (const auto& p : fit.parameters) {
    if (!p.identifiable) continue;
    ++identified;
    const double t = plant_value(truth.plant, p.name);
    std::printf("[ measured ] %s: fitted %.5g +/- %.2g, true %.5g (%+.1f std, %+.0f %%)\n",
                p.name.c_str(), p.value, p.std, t, (p.value - t) / p.std, 100 * (p.value - t) / t);
    // What these short logs (one PRBS, two 20-sample-hold staircases) pin down: within 50 %,
    // and the std underestimates the error (docs/fitting.md, "What is weak").
    EXPECT_NEAR(p.value, t, 0.5 * std::abs(t)) << p.name;
  }
  EXPECT_GE(identified, 3);
  // Validation on logs of other seeds and another PRBS centre, which the fit did not see.
  const ValveLog val = read_valve_log(prbs_log(truth, 21, "p2.h5", 0.22));
  const LogFit on_fit = evaluate_log(val, fit.valve.plant, 6);
  const LogFit on_base = evaluate_log(val, base.plant, 6);
  const LogFit on_truth = evaluate_log(val, truth.plant, 6);
  EXPECT_LT(on_fit.rmse_realisation, on_base.rmse_realisation);
  EXPECT_LT(on_fit.rmse_realisation, 1.5 * on_truth.floor)
      << "floor " << on_truth.floor << ", base " << on_base.rmse_realisation;
  // The written file reads back as a valve.
  const std::string file = path("fitted.yaml");
  {
    std::ofstream f(file);
    f << fitted_valve_yaml(fit.valve, "# test\n");
  }
  const ValveParams back = load_valve(file);
  EXPECT_NEAR(back.plant.inertia, fit.valve.plant.inertia, 1e-6 * fit.valve.plant.inertia);
  EXPECT_EQ(back.paper.r0, base.paper.r0);
}

// What the uncertainties are worth: on the logs of FitRecoversAMovedValveAndValidatesOnOtherSeeds,
// how many identifiable parameters fall within 2 of the reported std of the truth, for the
// local (Gauss-Newton and valley) std and for the parametric bootstrap's RMS error.
TEST_F(FitTest, BootstrapUncertaintyCoversTheTruth) {
  const ValveParams base = load_valve("valve1");
  const ValveParams truth = testing::moved_valve(base);
  const FitResult fit = fit_short_logs(base, truth, 8);
  int identified = 0, local = 0, boot = 0;
  for (const auto& p : fit.parameters) {
    if (!p.identifiable) {
      EXPECT_TRUE(std::isnan(p.boot_std)) << p.name;
      continue;
    }
    ++identified;
    ASSERT_TRUE(std::isfinite(p.boot_std)) << p.name;
    const double t = plant_value(truth.plant, p.name);
    const double err = std::abs(p.value - t);
    local += err <= 2.0 * p.std;
    boot += err <= 2.0 * p.boot_rmse();
    std::printf(
        "[ measured ] %s: fitted %.5g, true %.5g; std %.2g (%.1f std off), bootstrap std %.2g "
        "bias %+.2g RMS %.2g (%.1f off)\n",
        p.name.c_str(), p.value, t, p.std, err / p.std, p.boot_std, p.boot_bias, p.boot_rmse(),
        err / p.boot_rmse());
  }
  std::printf("[ measured ] within 2 std of the truth: local %d of %d, bootstrap %d of %d\n", local,
              identified, boot, identified);
  ASSERT_GE(identified, 3);
  // The bootstrap covers all but at most one, and never fewer than the local std.
  EXPECT_GE(boot, identified - 1);
  EXPECT_GE(boot, local);
}

TEST_F(FitTest, AParameterTheLogsDoNotMoveIsFlaggedAndLeftAtTheBase) {
  const ValveParams base = load_valve("valve1");
  // The PRBS at 16 % never drives the plate near its stop, where stiction_ratio_stop acts
  // (s(x) grows with x^2), and the inductance's 1 ms is far below the 50 ms sample.
  const std::vector<ValveLog> logs = {
      read_valve_log(prbs_log(testing::moved_valve(base), 3, "p.h5"))};
  FitOptions o;
  o.free = {"latency_s", "inductance_missing"};
  EXPECT_THROW(fit_valve(logs, base, o), ConfigError);
  o.free = {"latency_s", "coulomb_opening", "stiction_ratio_stop"};
  o.starts = 1;
  o.max_evals = 600;
  o.noise_seeds = 2;
  const FitResult fit = fit_valve(logs, base, o);
  ASSERT_EQ(fit.parameters.size(), 3u);
  const FitParameter& s1 = fit.parameters[2];
  EXPECT_FALSE(s1.identifiable) << s1.value << " +/- " << s1.std;
  EXPECT_EQ(fit.valve.plant.stiction_ratio_stop, base.plant.stiction_ratio_stop);
  bool warned = false;
  for (const auto& w : fit.warnings) warned = warned || w.find("stiction_ratio_stop") == 0;
  EXPECT_TRUE(warned);
}

std::string error_of(const std::string& p) {
  return testing::error_message([&] { read_valve_log(p); }, "");
}

TEST_F(FitTest, BadLogsAreRefusedNamingTheFileAndTheCause) {
  const ValveParams v = load_valve("valve1");
  const std::string good = prbs_log(v, 1, "good.h5");
  EXPECT_NO_THROW(read_valve_log(good));

  // Truncated: the first half of a good file.
  const std::string cut = path("truncated.h5");
  {
    std::ifstream in(good, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream out(cut, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  std::string e = error_of(cut);
  EXPECT_NE(e.find(cut), std::string::npos) << e;
  EXPECT_NE(e.find("truncated"), std::string::npos) << e;

  auto write = [&](const std::string& name, double period, double pwm, double angle0,
                   bool finite_pwm) {
    RunLog log = RunLog::create(path(name), {"", 0, "test"});
    for (int t = 0; t < 100; ++t) {
      StepRecord s;
      s.t = t;
      s.time_s = t * period;
      s.angle = t == 0 ? angle0 : 0.5;
      s.control = s.applied_control = finite_pwm ? pwm : NAN;
      log.record_step(0, s);
    }
    log.end_episode({});
    return path(name);
  };
  e = error_of(write("nopwm.h5", kFitPeriod, 0.3, 1.0, false));
  EXPECT_NE(e.find("no PWM"), std::string::npos) << e;
  e = error_of(write("slow.h5", 0.1, 0.3, 1.0, true));
  EXPECT_NE(e.find("another sample period"), std::string::npos) << e;
  EXPECT_NE(e.find("'steps/time_s' is 0.1 s after"), std::string::npos) << e;
  EXPECT_NE(e.find("slow.h5"), std::string::npos) << e;
  e = error_of(write("moving.h5", kFitPeriod, 0.3, 0.5, true));
  EXPECT_NE(e.find("not at rest"), std::string::npos) << e;
  e = error_of(path("absent.h5"));
  EXPECT_NE(e.find("no such log file"), std::string::npos) << e;

  // Truncated anywhere (the header, the middle, the last bytes): the file and the cause.
  {
    std::ifstream in(good, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (const double keep : {0.001, 0.3, 0.9, 0.999}) {
      const std::string p = path("cut_" + std::to_string(int(1000 * keep)) + ".h5");
      std::ofstream(p, std::ios::binary)
          .write(bytes.data(), static_cast<std::streamsize>(keep * double(bytes.size())));
      e = error_of(p);
      EXPECT_NE(e.find(p), std::string::npos) << keep << ": " << e;
      EXPECT_NE(e.find("truncated"), std::string::npos) << keep << ": " << e;
    }
  }

  // Files written by hand, as another tool would: the datasets given, nothing else.
  auto raw = [&](const std::string& name, const std::vector<std::pair<std::string, int>>& columns,
                 const std::string& prbs_start = "") {
    H5::H5File f(path(name), H5F_ACC_TRUNC);
    f.createGroup("steps");
    for (const auto& [column, n] : columns) {
      std::vector<double> v(n);
      for (int t = 0; t < n; ++t)
        v[t] = column == "time_s"    ? kFitPeriod * (t + 1)
               : column == "angle"   ? (t < 5 ? 1.0 : 0.5)
               : column == "episode" ? 0.0
                                     : 0.3;
      const hsize_t dims[1] = {hsize_t(n)};
      H5::DataSet ds =
          f.createDataSet("steps/" + column, H5::PredType::NATIVE_DOUBLE, H5::DataSpace(1, dims));
      ds.write(v.data(), H5::PredType::NATIVE_DOUBLE);
    }
    if (!prbs_start.empty()) {
      H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
      f.createAttribute("prbs_start", type, H5::DataSpace(H5S_SCALAR)).write(type, prbs_start);
    }
    return path(name);
  };
  const std::vector<std::pair<std::string, int>> full = {
      {"episode", 100}, {"time_s", 100}, {"angle", 100}, {"control", 100}};
  EXPECT_NO_THROW(read_valve_log(raw("raw_good.h5", full)));
  // No PWM dataset at all.
  e = error_of(raw("raw_nopwm.h5", {{"episode", 100}, {"time_s", 100}, {"angle", 100}}));
  EXPECT_NE(e.find("raw_nopwm.h5: no PWM"), std::string::npos) << e;
  EXPECT_NE(e.find("steps/applied_control"), std::string::npos) << e;
  // No angle: the dataset is named.
  e = error_of(raw("raw_noangle.h5", {{"episode", 100}, {"time_s", 100}, {"control", 100}}));
  EXPECT_NE(e.find("raw_noangle.h5: no dataset 'steps/angle'"), std::string::npos) << e;
  // A column cut short (a writer stopped between datasets).
  e = error_of(
      raw("raw_short.h5", {{"episode", 100}, {"time_s", 100}, {"angle", 60}, {"control", 100}}));
  EXPECT_NE(e.find("raw_short.h5: the step columns have different lengths"), std::string::npos)
      << e;
  // An attribute that is not a number, or not a sample of the log, names the attribute.
  for (const std::string bad : {"sixty", "60x", "-1", "100", "99999999999"}) {
    e = error_of(raw("raw_attr.h5", full, bad));
    EXPECT_NE(e.find("raw_attr.h5: attribute 'prbs_start' is '" + bad + "'"), std::string::npos)
        << e;
    EXPECT_NE(e.find("[0, 99]"), std::string::npos) << e;
  }
  EXPECT_EQ(read_valve_log(raw("raw_attr.h5", full, "60")).prbs_start, 60);

  // valverl fit on a bad log: the message names the file, the exit is non-zero, and no valve
  // file is written.
  const std::string out = path("never.yaml");
  const auto cli = testing::run_valverl("fit " + good + " " + cut + " --base valve1 --out " + out);
  EXPECT_EQ(cli.code, 2) << cli.text;
  EXPECT_NE(cli.text.find(cut + ": not a readable HDF5 run log"), std::string::npos) << cli.text;
  EXPECT_FALSE(fs::exists(out));

  // On a stop throughout (PWM 0: the spring holds the plate at rest): a warning, and a fit
  // on it alone is refused.
  ValveParams quiet = v;
  SimulatedValve sim(quiet);
  RecordingValve rec(sim);
  Rng rng(1);
  for (int t = 0; t < 200; ++t) rec.apply(0.0, rng);
  {
    RunLog log = RunLog::create(path("stop.h5"), {"", 0, "test"});
    write_log_episode(log, 0, rec.take(), kFitPeriod, {});
  }
  const ValveLog stop = read_valve_log(path("stop.h5"));
  EXPECT_TRUE(stop.episodes.empty());
  ASSERT_FALSE(stop.warnings.empty());
  EXPECT_NE(stop.warnings[0].find("on a stop throughout"), std::string::npos);
  // Held on the other stop (full PWM) throughout, as a log that began after the drive would
  // be: the same.
  {
    std::vector<LoggedSample> held;
    for (int t = 0; t < 200; ++t) held.push_back({v.control_max, 0.003 * (t % 3)});
    RunLog log = RunLog::create(path("driven.h5"), {"", 0, "test"});
    write_log_episode(log, 0, held, kFitPeriod, {});
  }
  const ValveLog driven = read_valve_log(path("driven.h5"));
  EXPECT_TRUE(driven.episodes.empty());
  ASSERT_FALSE(driven.warnings.empty());
  EXPECT_NE(driven.warnings[0].find("driven.h5: episode 0: the plate is on a stop throughout"),
            std::string::npos)
      << driven.warnings[0];
  try {
    fit_valve({stop}, v, FitOptions{});
    ADD_FAILURE() << "a fit on a log with the plate on a stop throughout was accepted";
  } catch (const ConfigError& err) {
    EXPECT_NE(std::string(err.what()).find("determine no parameter"), std::string::npos);
  }
}

}  // namespace
}  // namespace valverl
