#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/config.h"
#include "tests/common/error_message.h"

namespace valverl {
namespace {

struct Inner {
  double gain = 1.5;
  std::string mode = "fast";
  template <class V>
  void visit(V& v) {
    v("gain", gain, "a gain", Range{0.0, 10.0});
    v("mode", mode, "a mode", OneOf{"fast", "slow"});
  }
};

struct Outer {
  int count = 3;
  bool flag = false;
  std::vector<double> levels{0.1, 0.2};
  Inner inner;
  template <class V>
  void visit(V& v) {
    v("count", count, "a count", Range{1, 100});
    v("flag", flag, "a flag");
    v("levels", levels, "levels", Range{0.0, 1.0});
    v("inner", inner, "nested");
  }
};

std::string error_of(const std::string& yaml) {
  return testing::error_message(
      [&] { read_config<Outer>(parse_yaml(yaml, "exp.yaml"), "exp.yaml"); }, "");
}

TEST(Config, AbsentKeysKeepDefaults) {
  const Outer o = read_config<Outer>(parse_yaml("inner: {gain: 2}", "x.yaml"), "x.yaml");
  EXPECT_EQ(o.count, 3);
  EXPECT_DOUBLE_EQ(o.inner.gain, 2.0);
  EXPECT_EQ(o.inner.mode, "fast");
  EXPECT_EQ(o.levels.size(), 2u);
}

TEST(Config, ErrorsNameFileKeyValueAndRange) {
  EXPECT_EQ(error_of("inner: {gain: 12}"),
            "exp.yaml: key 'inner.gain': value 12 is out of range [0, 10]");
  EXPECT_EQ(error_of("count: 0"), "exp.yaml: key 'count': value 0 is out of range [1, 100]");
  EXPECT_EQ(error_of("inner: {mode: medium}"),
            "exp.yaml: key 'inner.mode': value 'medium' is not one of {fast, slow}");
  EXPECT_EQ(error_of("count: 2.5"), "exp.yaml: key 'count': value '2.5' is not an integer");
  EXPECT_EQ(error_of("inner: {gain: abc}"),
            "exp.yaml: key 'inner.gain': value 'abc' is not a number");
  EXPECT_EQ(error_of("flag: maybe"),
            "exp.yaml: key 'flag': value 'maybe' is not a boolean (true/false)");
  EXPECT_EQ(error_of("levels: [0.5, 2]"),
            "exp.yaml: key 'levels[1]': value 2 is out of range [0, 1]");
  EXPECT_EQ(error_of("inner: 3"), "exp.yaml: key 'inner': expected a mapping");
}

TEST(Config, UnknownKeyIsAnErrorListingTheKnownOnes) {
  const std::string e = error_of("inner: {gian: 2}");
  EXPECT_NE(e.find("exp.yaml: key 'inner.gian': unknown key"), std::string::npos) << e;
  EXPECT_NE(e.find("gain"), std::string::npos) << e;
}

TEST(Config, MalformedYamlNamesFileAndLine) {
  const std::string e = error_of("count: 3\ninner: {gain: [1,\n");
  EXPECT_NE(e.find("exp.yaml: malformed YAML at line"), std::string::npos) << e;
}

TEST(Config, MissingFileIsAConfigError) {
  EXPECT_THROW(load_yaml_file("/nonexistent/exp.yaml"), ConfigError);
}

// `base: OTHER.yaml`: OTHER's keys, then the file's over them, mappings merged key by key,
// anything else replaced; bases nest; a missing base, a non-scalar one and a cycle are
// errors naming the file and the key.
TEST(Config, BaseFilesAreMergedUnderTheFile) {
  const std::filesystem::path d =
      std::filesystem::temp_directory_path() / "valverl_test_config_base";
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d / "sub");
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(d / name) << text;
    return (d / name).string();
  };
  write("root.yaml", "count: 7\nlevels: [0.5, 0.6]\ninner: {gain: 2.0, mode: slow}\n");
  write("sub/mid.yaml", "base: ../root.yaml\ninner: {gain: 3.0}\n");
  const std::string leaf = write("leaf.yaml", "base: sub/mid.yaml\nlevels: [0.9]\nflag: true\n");
  const Outer o = read_config<Outer>(load_yaml_file(leaf), leaf);
  EXPECT_EQ(o.count, 7);                // from root, two bases down
  EXPECT_DOUBLE_EQ(o.inner.gain, 3.0);  // mid's, over root's
  EXPECT_EQ(o.inner.mode, "slow");      // root's: the mapping was merged, not replaced
  ASSERT_EQ(o.levels.size(), 1u);       // a list is replaced, not appended to
  EXPECT_DOUBLE_EQ(o.levels[0], 0.9);
  EXPECT_TRUE(o.flag);
  EXPECT_FALSE(load_yaml_file(leaf)["base"]);  // resolved away: read_config sees no `base`

  auto error = [](const std::string& file) {
    try {
      load_yaml_file(file);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string missing = write("missing.yaml", "base: nowhere.yaml\n");
  EXPECT_NE(error(missing).find(missing + ": key 'base': "), std::string::npos) << error(missing);
  EXPECT_NE(error(missing).find("does not exist"), std::string::npos);
  const std::string list = write("list.yaml", "base: [a.yaml]\n");
  EXPECT_NE(error(list).find("key 'base'"), std::string::npos) << error(list);
  write("a.yaml", "base: b.yaml\n");
  const std::string cycle = write("b.yaml", "base: a.yaml\n");
  EXPECT_NE(error(cycle).find("files deep"), std::string::npos) << error(cycle);
  std::filesystem::remove_all(d);
}

TEST(Config, OverridesAndRoundTrip) {
  YAML::Node n = parse_yaml("count: 5", "x.yaml");
  apply_overrides(n, {"inner.gain=0.25", "levels=[0.3]", "flag=true"});
  const Outer o = read_config<Outer>(n, "x.yaml");
  EXPECT_EQ(o.count, 5);
  EXPECT_DOUBLE_EQ(o.inner.gain, 0.25);
  EXPECT_TRUE(o.flag);
  ASSERT_EQ(o.levels.size(), 1u);
  // The emitted YAML reads back to the same values, with short numbers.
  const std::string text = yaml_to_string(to_yaml(o));
  EXPECT_NE(text.find("gain: 0.25"), std::string::npos) << text;
  const Outer back = read_config<Outer>(parse_yaml(text, "emitted"), "emitted");
  EXPECT_DOUBLE_EQ(back.inner.gain, 0.25);
  EXPECT_DOUBLE_EQ(back.levels[0], 0.3);
  EXPECT_THROW(apply_overrides(n, {"novalue"}), ConfigError);
}

TEST(Config, ShortestReprRoundTrips) {
  for (double x : {0.1, 1.0 / 3.0, 1e-300, -2.28, 12345.678}) {
    EXPECT_EQ(std::strtod(shortest_repr(x).c_str(), nullptr), x);
  }
  EXPECT_EQ(shortest_repr(0.1), "0.1");
}

struct WithSection {
  Outer outer;
  YAML::Node plugin;
  template <class V>
  void visit(V& v) {
    v("outer", outer, "nested");
    v("plugin", plugin, "a plug-in's own mapping");
  }
};

// The documentation `valverl config --describe` prints: one row per key, nested structs as
// dotted keys, the defaults as YAML, the constraint, a YAML::Node field as a section.
TEST(Config, DocCollectorDocumentsEveryKey) {
  Outer changed;
  changed.count = 7;
  const auto rows = document_config(changed, "top");
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_EQ(rows[0].key, "top.count");
  EXPECT_EQ(rows[0].default_value, "7");
  EXPECT_EQ(rows[0].allowed, "[1, 100]");
  EXPECT_EQ(rows[0].doc, "a count");
  EXPECT_EQ(rows[1].default_value, "false");
  EXPECT_EQ(rows[1].allowed, "{true, false}");
  EXPECT_EQ(rows[2].default_value, "[0.1, 0.2]");
  EXPECT_EQ(rows[3].key, "top.inner.gain");
  EXPECT_EQ(rows[3].default_value, "1.5");
  EXPECT_EQ(rows[4].key, "top.inner.mode");
  EXPECT_EQ(rows[4].allowed, "{fast, slow}");
  EXPECT_FALSE(rows[4].section);
  const auto with = document_config(WithSection{});
  ASSERT_EQ(with.size(), 6u);
  EXPECT_EQ(with[5].key, "plugin");
  EXPECT_TRUE(with[5].section);
  EXPECT_EQ(with[5].default_value, "");
}

}  // namespace
}  // namespace valverl
