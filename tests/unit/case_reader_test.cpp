// Strict case validation: every class of bad input is an InputError whose
// message names the origin, the key and what was expected.
#include "tethersim/io/case_reader.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <regex>

#include "support/test_cases.hpp"
#include "tethersim/io/case_schema.hpp"
#include "tethersim/errors.hpp"

namespace tethersim {
namespace {

using testing::table1_toml;

std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  return text.replace(pos, from.size(), to);
}

// Expects an InputError whose message contains every fragment.
void expect_input_error(const std::string& toml, const std::vector<std::string>& fragments,
                        const std::vector<std::string>& overrides = {}) {
  try {
    parse_case(toml, "bad.toml", overrides);
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    for (const auto& f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << "'" << f << "' not in: " << msg;
  }
}

TEST(CaseReader, ReadsTable1) {
  const Case c = testing::table1_case();
  EXPECT_DOUBLE_EQ(c.model.platform.mass, 2000.0);
  EXPECT_DOUBLE_EQ(c.model.target.velocity.x(), -2.0);
  EXPECT_EQ(c.model.tether.segments, 1);  // default
  EXPECT_TRUE(c.model.drum.brake);
  EXPECT_FALSE(c.model.controller.enabled);
  // k = EA/l = 324.5 N/m (paper §5). Table 1 rounds A = pi (0.5 mm)^2 = 7.854e-7 m^2
  // to 7.85e-7, a relative difference of 5e-4.
  constexpr double kTable1AreaRounding = 5e-4;
  EXPECT_NEAR(c.model.tether.EA() / c.model.tether.deployed_length, 324.5, kTable1AreaRounding * 324.5);
  EXPECT_NE(c.toml.find("mass"), std::string::npos);
}

TEST(CaseReader, AComponentOverrideSetsOneComponentOfAVectorKey) {
  // The case's own vector, one component replaced; later overrides see it.
  const Case c = parse_case(table1_toml(), "t.toml", {"target.velocity[1]=0.25", "target.velocity[0]=-1.5"});
  EXPECT_EQ(c.model.target.velocity, Vec3(-1.5, 0.25, 0.0));
  // A key the case leaves out: its default's other components (a rigid
  // target's angular velocity, default 0); a required key has none.
  const Case d = parse_case(table1_toml(), "t.toml", {"target.inertia=[10.0, 10.0, 10.0]", "target.angular_velocity[2]=0.5"});
  EXPECT_EQ(d.model.target.angular_velocity, Vec3(0.0, 0.0, 0.5));
  expect_input_error(replace(table1_toml(), "velocity = [0.0, 0.0, 0.0]", ""), {"platform.velocity", "give the whole key"},
                     {"platform.velocity[2]=0.5"});
  // The component's value is range-checked as the whole key is.
  expect_input_error(table1_toml(), {"target.velocity", "finite"}, {"target.velocity[0]=inf"});
  expect_input_error(table1_toml(), {"target.velocity", "index in [0, 2]"}, {"target.velocity[3]=1"});
  expect_input_error(table1_toml(), {"target.velocity", "index"}, {"target.velocity[x]=1"});
  expect_input_error(table1_toml(), {"target.mass", "not a vector key"}, {"target.mass[0]=1"});
  expect_input_error(table1_toml(), {"target.velocity", "a number"}, {"target.velocity[0]=[1]"});
}

TEST(CaseReader, UnknownKeyAndSection) {
  expect_input_error(replace(table1_toml(), "mass = 100.0", "mass = 100.0\nmas = 3"),
                     {"bad.toml", "target.mas", "unknown key"});
  expect_input_error(table1_toml() + "\n[tehter]\nsegments = 2\n", {"bad.toml", "tehter", "sections are"});
}

TEST(CaseReader, MissingRequiredKey) {
  expect_input_error(replace(table1_toml(), "youngs_modulus = 62.0e9", ""),
                     {"bad.toml", "tether.youngs_modulus", "missing", "Pa"});
  expect_input_error(replace(table1_toml(), "[target]\nmass = 100.0", "[target]"), {"target.mass", "missing"});
}

TEST(CaseReader, WrongTypes) {
  expect_input_error(replace(table1_toml(), "mass = 2000.0", "mass = \"heavy\""),
                     {"platform.mass", "expected a finite number", "got a string"});
  expect_input_error(replace(table1_toml(), "length_total = 300.0", "length_total = 300.0\nsegments = 2.5"),
                     {"tether.segments", "an integer"});
  expect_input_error(replace(table1_toml(), "velocity = [-2.0, 0.0, 0.0]", "velocity = [-2.0, 0.0]"),
                     {"target.velocity", "array of 3"});
  expect_input_error(replace(table1_toml(), "velocity = [-2.0, 0.0, 0.0]", "velocity = -2.0"),
                     {"target.velocity", "array of 3"});
  expect_input_error(replace(table1_toml(), "brake = true", "brake = 1"), {"drum.brake", "boolean"});
  expect_input_error(replace(table1_toml(), "[drum]", "drum = 3\n[drum2]"), {"drum"});
}

TEST(CaseReader, NonFiniteValues) {
  expect_input_error(replace(table1_toml(), "mass = 2000.0", "mass = nan"), {"platform.mass", "finite", "nan"});
  expect_input_error(replace(table1_toml(), "damping = 1.2", "damping = inf"), {"tether.damping", "inf"});
  expect_input_error(replace(table1_toml(), "velocity = [-2.0, 0.0, 0.0]", "velocity = [-2.0, nan, 0.0]"),
                     {"target.velocity"});
}

TEST(CaseReader, OutOfRange) {
  expect_input_error(replace(table1_toml(), "mass = 2000.0", "mass = -1.0"), {"platform.mass", "(0,"});
  expect_input_error(replace(table1_toml(), "efficiency = 0.81", "efficiency = 1.5"), {"motor.efficiency"});
  expect_input_error(replace(table1_toml(), "deployed_length = 150.0", "deployed_length = 400.0"),
                     {"tether.deployed_length", "length_total"});
  expect_input_error(replace(table1_toml(), "position = [0.0, 0.0, 0.0]", "position = [150.0, 0.0, 0.0]"),
                     {"platform.position", "contact"});
}

TEST(CaseReader, RigidTargetKeysAreCheckedAgainstEachOther) {
  const std::string rigid = replace(table1_toml(), "velocity = [-2.0, 0.0, 0.0]",
                                    "velocity = [-2.0, 0.0, 0.0]\ninertia = [15.0, 17.0, 20.0]");
  EXPECT_NO_THROW(parse_case(rigid, "rigid.toml"));
  // A quaternion is four numbers of norm 1.
  expect_input_error(rigid, {"target.attitude", "array of 4", "of 3"}, {"target.attitude=[1, 0, 0]"});
  expect_input_error(rigid, {"target.attitude", "unit quaternion", "norm"}, {"target.attitude=[0.9, 0.1, 0, 0]"});
  expect_input_error(rigid, {"target.attitude", "finite"}, {"target.attitude=[1, 0, nan, 0]"});
  // Moments: all positive, of a real body.
  expect_input_error(rigid, {"target.inertia", "triangle inequality"}, {"target.inertia=[1, 1, 5]"});
  expect_input_error(rigid, {"target.inertia", "three positive"}, {"target.inertia=[1, 0, 1]"});
  expect_input_error(rigid, {"target.inertia"}, {"target.inertia=[-1, -1, -1]"});
  // A point mass has no attitude to set.
  expect_input_error(table1_toml(), {"target.attachment", "point-mass"}, {"target.attachment=[1, 0, 0]"});
  expect_input_error(table1_toml(), {"target.angular_velocity", "point-mass"}, {"target.angular_velocity=[0, 0, 1]"});
}

TEST(CaseReader, AbsurdSizesAreRefusedUpFront) {
  expect_input_error(table1_toml(), {"tether.segments", "[1, " + std::to_string(kMaxSegments) + "]"},
                     {"tether.segments=1000000000"});
  expect_input_error(table1_toml(), {"simulation.output_dt", "limit"},
                     {"simulation.output_dt=1e-9", "simulation.t_end=1000"});
}

TEST(CaseReader, SyntaxErrorNamesLine) {
  expect_input_error("[simulation]\nt_end = = 3\n", {"bad.toml:2", "TOML syntax error"});
}

TEST(CaseReader, SetOverridesAnyKey) {
  const Case c = testing::table1_case({"tether.segments=64", "target.velocity=[-1.5, 0.25, 0]",
                                       "simulation.t_end=90", "controller.enabled=false"});
  EXPECT_EQ(c.model.tether.segments, 64);
  EXPECT_DOUBLE_EQ(c.model.target.velocity.y(), 0.25);
  EXPECT_DOUBLE_EQ(c.solver.t_end, 90.0);
  // The stored TOML carries the overrides.
  const Case again = parse_case(c.toml, "again.toml");
  EXPECT_EQ(again.model.tether.segments, 64);
  EXPECT_DOUBLE_EQ(again.model.target.velocity.y(), 0.25);
}

TEST(CaseReader, BadSetOverrides) {
  expect_input_error(table1_toml(), {"--set", "tether.segmnts", "unknown key", "segments"}, {"tether.segmnts=3"});
  expect_input_error(table1_toml(), {"--set", "expected KEY=VALUE"}, {"tether.segments"});
  expect_input_error(table1_toml(), {"--set", "tether.segments", "an integer"}, {"tether.segments=many"});
  expect_input_error(table1_toml(), {"tether.segments", "an integer"}, {"tether.segments=\"3\""});
  expect_input_error(table1_toml(), {"platform.mass", "(0,"}, {"platform.mass=-5"});
}

TEST(CaseReader, MissingFile) {
  try {
    read_case("/nonexistent/case.toml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/case.toml"), std::string::npos);
  }
}

TEST(CaseReader, EveryShippedCaseIsValid) {
  for (const char* name : {"cases/paper_open_loop.toml", "cases/paper_closed_loop.toml", "cases/paper_closed_loop_12V.toml",
                           "cases/ground_experiment_open_loop.toml", "cases/ground_experiment_closed_loop.toml",
                           "cases/paper_payout_brake.toml", "cases/bench_snap_taut.toml"})
    EXPECT_NO_THROW(read_case(testing::source_path(name)));
}

TEST(CaseSchema, MarkdownListsEveryKey) {
  const std::string md = schema_markdown();
  for (const KeySpec& k : case_schema()) {
    EXPECT_NE(md.find("`" + k.path + "`"), std::string::npos) << k.path;
    // A '|' in a cell would split the README's table.
    EXPECT_EQ((k.doc + k.unit).find('|'), std::string::npos) << k.path;
  }
}

}  // namespace
}  // namespace tethersim
