// The feet's contact geometry as a randomisation term (domain_randomization.foot_geometry): each episode one of
// the box, the three capsules or the four spheres the MJCF carries on each foot collides, with its radius drawn
// and its lowest point on the box's sole, so the robot stands as high on any of them; exact resume with it on.
#include <gtest/gtest.h>

#include <set>

#include "envs/randomization/randomizer.h"
#include "envs/robot/robot_sim.h"
#include "tracking_fixture.h"

namespace mimicpool {
namespace {

using ::mimicpool::testing::ResumesExactly;

// The root height after 1 s standing in the default pose with `s` applied, and the geoms that touched the floor.
double StandOn(const Robot& robot, const Randomizer& r, const DrSample& s, std::set<std::string>* touching) {
  RobotSimOptions so;
  so.own_model = true;
  RobotSim sim(robot, so);
  r.Apply(s, sim.own_model(), &sim.gains());
  robot.SetDefaultState(sim.data());
  sim.FinishReset();
  const std::vector<double> zero(robot.num_joints(), 0.0);
  for (int k = 0; k < 50; ++k) EXPECT_TRUE(sim.Step(zero, nullptr, nullptr));
  const mjData* d = sim.data();
  for (int c = 0; c < d->ncon; ++c)
    for (int g : {d->contact[c].geom1, d->contact[c].geom2})
      if (robot.model()->geom_bodyid[g] != 0) touching->insert(mj_id2name(robot.model(), mjOBJ_GEOM, g));
  return d->qpos[2];
}

TEST(FootGeometry, EachEpisodeStandsOnOneVariantAtTheBoxsHeight) {
  const std::shared_ptr<const Robot> robot = Robot::Load(LoadRobotConfig(kDefaultRobotConfig));
  DrConfig cfg;
  cfg.foot_geometry.enabled = true;
  const Randomizer r(cfg, *robot);
  int counts[3] = {0, 0, 0};
  std::mt19937_64 rng(3);
  for (int k = 0; k < 90; ++k) {
    const DrSample s = r.Sample(rng);
    ASSERT_GE(s.foot_variant, 0);
    ASSERT_LE(s.foot_variant, 2);
    ++counts[s.foot_variant];
    EXPECT_GE(s.foot_radius, 0.005);
    EXPECT_LE(s.foot_radius, 0.02);
  }
  for (int c : counts) EXPECT_GT(c, 15) << "equal odds";
  const char* names[3] = {"_foot_collision", "_foot_collision_capsule_", "_foot_collision_sphere_"};
  double height[3];
  for (int v = 0; v < 3; ++v) {
    DrSample s = r.Sample(rng);
    s.foot_variant = v;
    s.foot_radius = v == 2 ? 0.006 : 0.015;
    std::set<std::string> touching;
    height[v] = StandOn(*robot, r, s, &touching);
    ASSERT_FALSE(touching.empty()) << v;
    for (const std::string& g : touching) {
      EXPECT_NE(g.find(names[v]), std::string::npos) << "variant " << v << " touches through " << g;
      if (v == 0) {
        EXPECT_EQ(g.find("_capsule_"), std::string::npos) << g;
      }
    }
  }
  EXPECT_NEAR(height[1], height[0], 0.005) << "capsules: the sole stays the box's";
  EXPECT_NEAR(height[2], height[0], 0.005) << "spheres";
  // Off (the default), the robot is the modelled one: the variants never collide.
  std::set<std::string> touching;
  const Randomizer off(DrConfig{}, *robot);
  StandOn(*robot, off, off.Sample(rng), &touching);
  for (const std::string& g : touching) EXPECT_EQ(g.find("_foot_collision_"), std::string::npos) << g;
}

TEST(EnvPool, SaveAndLoadStateContinuesExactlyWithTheFootGeometryDrawn) {
  EXPECT_TRUE(ResumesExactly({"domain_randomization.foot_geometry.enabled=true"}));
}

}  // namespace
}  // namespace mimicpool
