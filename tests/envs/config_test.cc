#include "envs/common/config.h"

#include <gtest/gtest.h>

#include "envs/common/error.h"
#include "test_util.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::TempDir;
using ::mimicpool::testing::WriteFile;

TEST(Config, ReadsTypedValuesAndDefaults) {
  Config c = Config::FromString("[a]\nx = 2\ny = 1.5\nname = \"g1\"\nv = [1, 2.5]\n", "t.toml");
  ConfigSection a = c.Section("a");
  EXPECT_EQ(a.GetInt("x"), 2);
  EXPECT_DOUBLE_EQ(a.GetDouble("x"), 2.0);  // an integer is a valid number
  EXPECT_DOUBLE_EQ(a.GetDouble("y"), 1.5);
  EXPECT_EQ(a.GetString("name"), "g1");
  EXPECT_EQ(a.GetDoubles("v"), (std::vector<double>{1, 2.5}));
  EXPECT_EQ(a.GetInt("absent", 7), 7);
  c.CheckAllUsed();
  // Defaults are recorded, so the dump is the resolved config.
  EXPECT_NE(c.Dump().find("absent = 7"), std::string::npos);
}

enum class Shape { kBox, kCapsule, kSphere };
const EnumNames<Shape> kShapeNames{{{Shape::kBox, "box"}, {Shape::kCapsule, "capsule"}, {Shape::kSphere, "sphere"}}};

TEST(Config, AnEnumSettingReadsItsNameRecordsItsDefaultAndRefusesOthersListingTheNames) {
  Config c = Config::FromString("[a]\nfoot = \"capsule\"\nbad = \"cube\"\n", "t.toml");
  const ConfigSection a = c.Section("a");
  EXPECT_EQ(a.GetEnum("foot", Shape::kBox, kShapeNames), Shape::kCapsule);
  EXPECT_EQ(a.GetEnum("absent", Shape::kSphere, kShapeNames), Shape::kSphere);
  EXPECT_EQ(a.GetString("absent"), "sphere") << "the default is recorded by its name";
  EXPECT_EQ(ErrorOf([&] { a.GetEnum("bad", Shape::kBox, kShapeNames); }),
            "t.toml: a.bad: expected \"box\", \"capsule\" or \"sphere\", got \"cube\"");
  EXPECT_STREQ(kShapeNames.Name(Shape::kSphere), "sphere");
  EXPECT_EQ(ErrorOf([&] { ParseEnum(kShapeNames, "tube", "--foot"); }),
            "--foot: expected \"box\", \"capsule\" or \"sphere\", got \"tube\"");
}

TEST(Config, UnknownKeyIsAnErrorNamingFileAndKey) {
  Config c = Config::FromString("[robot]\nname = \"g1\"\nactoin_scale = 0.5\n", "my.toml");
  c.Section("robot").GetString("name");
  const std::string msg = ErrorOf([&] { c.CheckAllUsed(); });
  EXPECT_NE(msg.find("my.toml"), std::string::npos) << msg;
  EXPECT_NE(msg.find("robot.actoin_scale"), std::string::npos) << msg;
}

TEST(Config, TypeAndSizeErrorsNameTheField) {
  Config c = Config::FromString("[r]\nkp = [1, 2]\ns = \"x\"\n", "g.toml");
  EXPECT_NE(ErrorOf([&] { c.Section("r").GetDoubles("kp", 3, "one per joint"); }).find("g.toml: r.kp: expected 3 numbers"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { c.Section("r").GetDouble("s"); }).find("r.s: expected a number, got a string"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { c.Section("r").GetDouble("missing"); }).find("r.missing: missing"), std::string::npos);
}

TEST(Config, OverridesReplaceAndCreateValues) {
  Config c = Config::FromString("[physics]\ntimestep = 0.002\n", "p.toml");
  c.ApplyOverride("physics.timestep=0.005");
  c.ApplyOverride("physics.mode=implicit");  // a bare word is a string
  c.ApplyOverride("robot.kp=[1, 2, 3]");
  EXPECT_DOUBLE_EQ(c.Section("physics").GetDouble("timestep"), 0.005);
  EXPECT_EQ(c.Section("physics").GetString("mode"), "implicit");
  EXPECT_EQ(c.Section("robot").GetDoubles("kp").size(), 3u);
  EXPECT_NE(ErrorOf([&] { c.ApplyOverride("no_equals_sign"); }).find("expected KEY=VALUE"), std::string::npos);
}

TEST(Config, ParseErrorsNameFileAndLine) {
  TempDir dir;
  WriteFile(dir.Path("bad.toml"), "[a]\nx = 1\ny = = 2\n");
  const std::string msg = ErrorOf([&] { Config::Load(dir.Path("bad.toml")); });
  EXPECT_NE(msg.find("bad.toml:3"), std::string::npos) << msg;
  EXPECT_NE(ErrorOf([&] { Config::Load(dir.Path("none.toml")); }).find("not found"), std::string::npos);
}

TEST(Config, BaseFileIsMergedUnderTheVariant) {
  TempDir dir;
  WriteFile(dir.Path("base.toml"), "[a]\nx = 1\ny = 2\n[b]\nz = 3\n");
  WriteFile(dir.Path("variant.toml"), "base = \"base.toml\"\n[a]\ny = 20\n");
  Config c = Config::Load(dir.Path("variant.toml"));
  EXPECT_EQ(c.Section("a").GetInt("x"), 1);
  EXPECT_EQ(c.Section("a").GetInt("y"), 20);
  EXPECT_EQ(c.Section("b").GetInt("z"), 3);
  c.CheckAllUsed();
}

// Found by fuzzing (tests/fuzz/regressions/config): an override created a section whose name was not UTF-8,
// which the config could not write back as it had read it.
TEST(Config, OverrideKeysMustBeBareKeysAndValuesUtf8) {
  Config c = Config::FromString("[ppo]\nnum_envs = 8\n", "t.toml");
  EXPECT_NE(ErrorOf([&] { c.ApplyOverride("netwo\xedrk.init_std=0.5"); }).find("key parts must be letters, digits"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { c.ApplyOverride("ppo..num_envs=3"); }).find("key parts must be"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { c.ApplyOverride("run.name=ab\xff"); }).find("not valid UTF-8"), std::string::npos);
  c.ApplyOverride("run.name=caf\xc3\xa9");  // valid UTF-8 is fine
  EXPECT_EQ(c.Section("run").GetString("name"), "caf\xc3\xa9");
  EXPECT_EQ(Config::FromString(c.Dump(), "again").Dump(), c.Dump());
}

TEST(Config, BaseCycleNamesTheChain) {
  TempDir dir;
  WriteFile(dir.Path("a.toml"), "base = \"b.toml\"\n");
  WriteFile(dir.Path("b.toml"), "base = \"a.toml\"\n");
  EXPECT_NE(ErrorOf([&] {
              Config::Load(dir.Path("a.toml"));
            }).find("'base' chain is a cycle: " + dir.Path("a.toml") + " -> " + dir.Path("b.toml") + " -> "),
            std::string::npos);
  // Found by fuzzing (tests/fuzz/regressions/config): base = "" named the folder, and toml++'s error named
  // neither file.
  WriteFile(dir.Path("d.toml"), "base = \"\"\n");
  EXPECT_NE(ErrorOf([&] { Config::Load(dir.Path("d.toml")); }).find(dir.Path("d.toml") + ": base: "),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { Config::Load(dir.Path("d.toml")); }).find("not a config file (a folder?)"),
            std::string::npos);
  WriteFile(dir.Path("c.toml"), "base = \"missing.toml\"\n");
  EXPECT_NE(ErrorOf([&] { Config::Load(dir.Path("c.toml")); }).find(dir.Path("c.toml") + ": base: "),
            std::string::npos);
}

}  // namespace
}  // namespace mimicpool
