// The term core every task's step uses (mjlab's RewTerm and DoneTerm): a task lists its reward terms as
// {name, function, default weight, parameters} and its termination terms as {name, function, time-out or
// not}; this header reads the weights and parameters from [rewards], sums the weighted terms, and finds the
// term that ends an episode. A term's function is a pure function of the task's input struct, so each can
// be tested on a constructed state. episode_record.h names the info slots from the same tables.
#pragma once

#include <string>
#include <vector>

#include "envs/common/config.h"
#include "envs/common/error.h"

namespace mimicpool {

// A parameter of a reward term: `[rewards] <key>`, read into `params.*value` (its default is the member's
// initial value). `positive`: the parameter divides, so it must be > 0.
template <class Params>
struct TermParam {
  const char* key;
  double Params::*value;
  bool positive = false;
};

// A reward term: `[rewards] <name> = weight` (weight x value x control dt joins the step's reward; weight 0:
// not computed); its episode sum is the info row's `rew/<name>`. Tracking terms are in [0, 1], penalties >= 0.
template <class In, class Params>
struct RewardTerm {
  const char* name;
  double (*value)(const In& in);
  double default_weight;
  std::vector<TermParam<Params>> params;
};

// A term with its configured weight; `index` is its place in the task's table (and its rew/ slot).
template <class In>
struct WeightedTerm {
  int index;
  double (*value)(const In& in);
  double weight;
};

// Reads every term's weight and parameters from `[rewards]`; returns the terms of non-zero weight, in table order.
template <class In, class Params>
std::vector<WeightedTerm<In>> ReadRewardTerms(const std::vector<RewardTerm<In, Params>>& table, const ConfigSection& r,
                                              Params* params) {
  std::vector<WeightedTerm<In>> active;
  for (size_t t = 0; t < table.size(); ++t) {
    const RewardTerm<In, Params>& term = table[t];
    const double weight = r.GetDouble(term.name, term.default_weight);
    for (const TermParam<Params>& p : term.params) {
      double& v = params->*p.value;
      v = r.GetDouble(p.key, v);
      if (p.positive && !(v > 0)) throw Error(r.Where(p.key) + ": expected > 0");
    }
    if (weight != 0) active.push_back({static_cast<int>(t), term.value, weight});
  }
  return active;
}

// The step's reward: the sum of weight x value x dt over `terms`, each also added to its episode sum.
template <class In>
double AddRewardTerms(const std::vector<WeightedTerm<In>>& terms, const In& in, double dt, std::vector<double>* sums) {
  double reward = 0;
  for (const WeightedTerm<In>& t : terms) {
    const double r = t.weight * t.value(in) * dt;
    reward += r;
    (*sums)[t.index] += r;
  }
  return reward;
}

// The names of a table's terms, in order (the rew/ or term/ slots).
template <class Table>
std::vector<std::string> TermNames(const Table& table) {
  std::vector<std::string> names;
  for (const auto& t : table) names.push_back(t.name);
  return names;
}

// Index of the term called `name` in `table`, -1 if there is none.
template <class Table>
int TermIndex(const Table& table, const std::string& name) {
  for (size_t t = 0; t < table.size(); ++t)
    if (name == table[t].name) return static_cast<int>(t);
  return -1;
}

// A termination term: `ended` says the episode ends at this step. A failure (time_out false) terminates it
// (no bootstrap) and is counted as `term/<name>`; a time limit (time_out true) truncates it (bootstrapped)
// and is counted as the info row's `time_out`. `training_only`: not checked in evaluation mode.
template <class In>
struct TerminationTerm {
  const char* name;
  bool (*ended)(const In& in);
  bool time_out = false;
  bool training_only = false;
};

// What ended an episode at this step: `reason`, the failure's slot among the table's failures (-1: none;
// the episode record adds the physics blow-up after them), or a time limit.
struct StepEnd {
  int reason = -1;
  bool time_out = false;
  bool ended() const { return reason >= 0 || time_out; }
};

// The failures of a table first, in order, then its time limits (a step that fails and runs out of time
// fails); a term marked training_only is skipped in evaluation.
template <class In>
StepEnd CheckTerminations(const std::vector<TerminationTerm<In>>& table, const In& in, bool evaluation) {
  int failure = 0;
  for (const TerminationTerm<In>& t : table) {
    if (t.time_out) continue;
    if (!(evaluation && t.training_only) && t.ended(in)) return {failure, false};
    ++failure;
  }
  for (const TerminationTerm<In>& t : table)
    if (t.time_out && !(evaluation && t.training_only) && t.ended(in)) return {-1, true};
  return {};
}

// The names of a table's failures (its term/ slots), in order.
template <class In>
std::vector<std::string> FailureNames(const std::vector<TerminationTerm<In>>& table) {
  std::vector<std::string> names;
  for (const TerminationTerm<In>& t : table)
    if (!t.time_out) names.push_back(t.name);
  return names;
}

}  // namespace mimicpool
