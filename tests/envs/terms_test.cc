// The term core (envs/tasks/terms.h) and the episode record (envs/tasks/episode_record.h) on a toy task.
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "envs/common/config.h"
#include "envs/randomization/randomizer.h"
#include "envs/tasks/amo/amo_rewards.h"
#include "envs/tasks/tracking/rewards.h"
#include "envs/tasks/episode_record.h"
#include "envs/tasks/terms.h"

namespace mimicpool {
namespace {

struct ToyParams {
  double scale = 2.0, sigma = 0.5;
};
struct ToyIn {
  double error;
  const ToyParams& p;
  bool down;
  int steps;
};
double Track(const ToyIn& in) { return std::exp(-in.p.scale * in.error); }
double Sigma(const ToyIn& in) { return in.p.sigma; }
double One(const ToyIn&) { return 1.0; }
const std::vector<RewardTerm<ToyIn, ToyParams>> kRewards = {
    {"track", Track, 1.0, {{"track_scale", &ToyParams::scale}}},
    {"sigma", Sigma, 0.0, {{"sigma_value", &ToyParams::sigma, true}}},
    {"alive", One, 0.5, {}},
};
bool Down(const ToyIn& in) { return in.down; }
bool Big(const ToyIn& in) { return in.error > 10; }
bool Limit(const ToyIn& in) { return in.steps >= 3; }
const std::vector<TerminationTerm<ToyIn>> kEnds = {
    {"down", Down, false, true},
    {"limit", Limit, true},
    {"big_error", Big},
};

TEST(Terms, WeightsAndParametersAreReadByNameAndAZeroWeightIsNotComputed) {
  Config config = Config::FromString("[rewards]\ntrack = 2.0\ntrack_scale = 3.0\n", "toy.toml");
  ToyParams p;
  const auto terms = ReadRewardTerms(kRewards, config.Section("rewards"), &p);
  ASSERT_EQ(terms.size(), 2u);  // sigma has weight 0
  EXPECT_EQ(terms[0].index, 0);
  EXPECT_EQ(terms[0].weight, 2.0);
  EXPECT_EQ(terms[1].index, 2);
  EXPECT_EQ(terms[1].weight, 0.5);
  EXPECT_EQ(p.scale, 3.0);
  EXPECT_EQ(p.sigma, 0.5) << "a parameter not in the file keeps its default";
  std::vector<double> sums(kRewards.size(), 0.0);
  const ToyIn in{0.1, p, false, 1};
  const double r = AddRewardTerms(terms, in, 0.02, &sums);
  EXPECT_DOUBLE_EQ(sums[0], 2.0 * std::exp(-0.3) * 0.02);
  EXPECT_EQ(sums[1], 0.0);
  EXPECT_DOUBLE_EQ(sums[2], 0.5 * 0.02);
  EXPECT_DOUBLE_EQ(r, sums[0] + sums[2]);
  EXPECT_EQ(TermNames(kRewards), (std::vector<std::string>{"track", "sigma", "alive"}));
  EXPECT_EQ(TermIndex(kRewards, "alive"), 2);
  EXPECT_EQ(TermIndex(kRewards, "nope"), -1);
}

TEST(Terms, APositiveParameterRefusesZeroNamingTheFileAndKey) {
  Config config = Config::FromString("[rewards]\nsigma_value = 0.0\n", "toy.toml");
  ToyParams p;
  try {
    ReadRewardTerms(kRewards, config.Section("rewards"), &p);
    FAIL() << "sigma = 0 was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("toy.toml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("rewards.sigma_value"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("expected > 0"), std::string::npos) << e.what();
  }
}

// A parameter key that is also a term's name would read the term's weight as the parameter.
template <class Table>
void ExpectKeysUnique(const Table& table, const char* task) {
  std::set<std::string> keys;
  for (const auto& t : table) EXPECT_TRUE(keys.insert(t.name).second) << task << ": " << t.name;
  for (const auto& t : table)
    for (const auto& p : t.params) EXPECT_TRUE(keys.insert(p.key).second) << task << ": " << p.key;
}

TEST(Terms, EveryTasksTermNamesAndParameterKeysAreDistinct) {
  ExpectKeysUnique(RewardTable(), "tracking");
  ExpectKeysUnique(AmoRewardTable(), "amo");
}

TEST(Terms, FailuresComeBeforeTimeLimitsAndTrainingOnlyTermsAreSkippedInEvaluation) {
  const ToyParams p;
  EXPECT_EQ(FailureNames(kEnds), (std::vector<std::string>{"down", "big_error"}));
  StepEnd e = CheckTerminations(kEnds, ToyIn{0, p, false, 1}, false);
  EXPECT_FALSE(e.ended());
  e = CheckTerminations(kEnds, ToyIn{0, p, false, 3}, false);
  EXPECT_TRUE(e.time_out);
  EXPECT_EQ(e.reason, -1);
  e = CheckTerminations(kEnds, ToyIn{20, p, false, 3}, false);
  EXPECT_FALSE(e.time_out) << "a failure on the last step is a failure";
  EXPECT_EQ(e.reason, 1) << "big_error is the second failure";
  e = CheckTerminations(kEnds, ToyIn{20, p, true, 1}, false);
  EXPECT_EQ(e.reason, 0) << "the first failure in table order";
  e = CheckTerminations(kEnds, ToyIn{0, p, true, 1}, true);
  EXPECT_FALSE(e.ended()) << "down is training-only";
}

struct Row {
  std::vector<float> info;
  float reward = -1;
  uint8_t terminated = 9, truncated = 9;
  StepSlot slot;
  explicit Row(size_t n) : info(n, 0.f) {
    slot.reward = &reward;
    slot.terminated = &terminated;
    slot.truncated = &truncated;
    slot.info = info.data();
  }
};

TEST(EpisodeRecord, NamesItsSlotsAndEndsAStepOnAFailureATimeLimitOrABlowUp) {
  InfoNames info;
  EpisodeSlots s;
  s.AddEpisode(&info);
  s.AddPhysicsReset(&info);
  const int own = info.Add("step/own");
  s.AddRewards(TermNames(kRewards), &info);
  s.AddFailures(FailureNames(kEnds), &info);
  EXPECT_EQ(info.names, (std::vector<std::string>{"done", "time_out", "episode_length", "episode_return",
                                                  "physics_reset", "step/own", "rew/track", "rew/sigma", "rew/alive",
                                                  "term/down", "term/big_error", "term/physics"}));
  EXPECT_EQ(own, 5);
  EXPECT_EQ(s.physics_reason(), 2);
  long resets = 0;

  EpisodeRecord rec;
  rec.Start(3);
  rec.steps = 1;
  rec.terms = {0.1, 0, 0.2};
  Row going(info.names.size());
  EXPECT_FALSE(rec.EndStep(s, true, {}, 0.3, &resets, going.slot).ended());
  EXPECT_FLOAT_EQ(going.reward, 0.3f);
  EXPECT_EQ(going.terminated, 0);
  EXPECT_EQ(going.truncated, 0);
  EXPECT_EQ(going.info[s.done], 0.f);

  rec.steps = 2;
  Row out(info.names.size());
  EXPECT_TRUE(rec.EndStep(s, true, {-1, true}, 0.2, &resets, out.slot).time_out);
  EXPECT_EQ(out.terminated, 0);
  EXPECT_EQ(out.truncated, 1);
  EXPECT_EQ(out.info[s.done], 1.f);
  EXPECT_EQ(out.info[s.time_out], 1.f);
  EXPECT_EQ(out.info[s.length], 2.f);
  EXPECT_FLOAT_EQ(out.info[s.episode_return], 0.5f);
  EXPECT_FLOAT_EQ(out.info[s.first_reward + 2], 0.2f);
  EXPECT_EQ(resets, 0);

  rec.Start(3);
  Row fail(info.names.size());
  EXPECT_EQ(rec.EndStep(s, true, {1, false}, 0.1, &resets, fail.slot).reason, 1);
  EXPECT_EQ(fail.terminated, 1);
  EXPECT_EQ(fail.truncated, 0);
  EXPECT_EQ(fail.info[s.first_failure + 1], 1.f);

  // A non-finite reward is a blow-up even on a step that ran out of time; so is physics that failed.
  rec.Start(3);
  Row nan(info.names.size());
  const StepEnd e = rec.EndStep(s, true, {-1, true}, std::nan(""), &resets, nan.slot);
  EXPECT_EQ(e.reason, s.physics_reason());
  EXPECT_FALSE(e.time_out);
  EXPECT_EQ(nan.reward, 0.f);
  EXPECT_EQ(nan.terminated, 1);
  EXPECT_EQ(nan.info[s.physics_reset], 1.f);
  EXPECT_EQ(nan.info[s.first_failure + s.physics_reason()], 1.f);
  EXPECT_EQ(rec.episode_return, 0.0);
  Row blew(info.names.size());
  EXPECT_EQ(rec.EndStep(s, false, {0, false}, 0.0, &resets, blew.slot).reason, s.physics_reason());
  EXPECT_EQ(blew.info[s.first_failure], 0.f) << "the blow-up, not the failure, ended it";
  EXPECT_EQ(resets, 2);
}

TEST(Randomization, EveryTermIsReadByItsKeyAndOneListSaysWhichWriteTheModel) {
  std::string text = "[domain_randomization]\n";
  for (const DrTermInfo& t : DrTerms()) text += std::string(t.key) + ".enabled = true\n";
  Config config = Config::FromString(text, "dr.toml");
  DrConfig dr = ParseDrConfig(config.Section("domain_randomization"));
  config.CheckAllUsed();
  for (const DrTermInfo& t : DrTerms()) EXPECT_TRUE((dr.*t.term).enabled) << t.key;
  EXPECT_TRUE(dr.ModifiesModel());
  dr.DisableAll();
  for (const DrTermInfo& t : DrTerms()) EXPECT_FALSE((dr.*t.term).enabled) << t.key;
  EXPECT_FALSE(dr.ModifiesModel());
  dr.kp.enabled = true;
  EXPECT_FALSE(dr.ModifiesModel()) << "Kp lives in our PD gains, not in the model";
  dr.kd.enabled = true;
  EXPECT_TRUE(dr.ModifiesModel()) << "Kd may be the model's joint damping";
}

}  // namespace
}  // namespace mimicpool
