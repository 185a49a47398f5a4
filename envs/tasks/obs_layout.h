// An observation layout: named groups (one flat float32 row per env each) of named terms. Any task builds
// one from its config; `mimicpool env layout` prints it and every exported policy carries it, so that a
// deployment knows what to feed.
#pragma once

#include <string>
#include <vector>

#include "envs/common/error.h"
#include "envs/tasks/policy_fields.h"

namespace mimicpool {

struct ObsTerm {
  std::string name;
  int dim = 0;
  double scale = 1.0;  // multiplies the value (after noise) before it is written
  double noise = 0.0;  // uniform +- noise in noisy groups, in the value's own units, before scaling
  std::string what;    // one line for the layout printout
};

struct ObsGroup {
  std::string name;
  std::vector<ObsTerm> terms;
  int dim = 0;
  bool noisy = false;                         // terms get their sensor noise
  std::string note;                           // printed beside the group's name
  int Offset(const std::string& term) const;  // -1 if absent
};

struct ObsLayout {
  std::vector<ObsGroup> groups;
  const ObsGroup& group(const std::string& name) const;
  // Human-readable table: every group's terms with offsets, sizes, scales and noise.
  std::string ToText() const;
  // One group as an exported policy describes it: fills `fields`' obs_dim, obs_noisy and obs_terms (with
  // offsets; noise 0 in a group without noise).
  void DescribeGroup(const std::string& name, TaskPolicyFields* fields) const;
};

// Bounded output of one term's writer: Put beyond the term's size is counted, not written, so that the
// group writer can name a writer whose size disagrees with its layout entry.
struct ObsOut {
  double* data;
  int capacity;
  int count = 0;
  void Put(double v) {
    if (count < capacity) data[count] = v;
    ++count;
  }
};

// A term as a task defines it: its layout entry and the writer of its raw values (before noise and scale),
// reading the task's per-env `Source`.
template <typename Source>
struct ObsTermWriter {
  ObsTerm entry;
  void (*write)(const Source& src, ObsOut& out);
};

// A layout with, per group and term, its writer.
template <typename Source>
struct ObsWriters {
  ObsLayout layout;
  std::vector<std::vector<void (*)(const Source&, ObsOut&)>> writers;  // [group][term]
  void AddGroup(const std::string& name, const std::vector<ObsTermWriter<Source>>& terms, bool noisy,
                const std::string& note = "") {
    ObsGroup g{name, {}, 0, noisy, note};
    writers.emplace_back();
    for (const ObsTermWriter<Source>& t : terms) {
      g.terms.push_back(t.entry);
      g.dim += t.entry.dim;
      writers.back().push_back(t.write);
    }
    layout.groups.push_back(g);
  }
  // Writes group `g` into `row`: per term its writer's values (their count checked against the entry), plus
  // `noise(amplitude)` when `noisy` and the term has noise, times the term's scale. `before(k)` runs before
  // term k is written (a history term may need the terms before it). `scratch` holds the widest term.
  template <typename Noise, typename Before>
  void WriteGroup(int g, const Source& src, bool noisy, Noise&& noise, Before&& before, std::vector<double>* scratch,
                  float* row) const {
    const ObsGroup& group = layout.groups[g];
    int offset = 0;
    for (size_t k = 0; k < group.terms.size(); ++k) {
      const ObsTerm& t = group.terms[k];
      before(static_cast<int>(k));
      if (scratch->size() < static_cast<size_t>(t.dim)) scratch->resize(t.dim);
      ObsOut out{scratch->data(), t.dim};
      writers[g][k](src, out);
      if (out.count != t.dim)
        throw Error("observation term '" + t.name + "' of group '" + group.name + "' wrote " +
                    std::to_string(out.count) + " values; its layout entry says " + std::to_string(t.dim));
      const bool draw = noisy && t.noise != 0;
      for (int i = 0; i < t.dim; ++i)
        row[offset + i] = static_cast<float>(((*scratch)[i] + (draw ? noise(t.noise) : 0.0)) * t.scale);
      offset += t.dim;
    }
  }
};

}  // namespace mimicpool
