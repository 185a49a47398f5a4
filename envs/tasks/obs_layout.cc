#include "envs/tasks/obs_layout.h"

#include <cstdio>
#include <sstream>

#include "envs/common/error.h"

namespace mimicpool {

int ObsGroup::Offset(const std::string& term) const {
  int offset = 0;
  for (const auto& t : terms) {
    if (t.name == term) return offset;
    offset += t.dim;
  }
  return -1;
}

const ObsGroup& ObsLayout::group(const std::string& name) const {
  for (const auto& g : groups)
    if (g.name == name) return g;
  throw Error("observation layout has no group '" + name + "'");
}

std::string ObsLayout::ToText() const {
  std::ostringstream os;
  char line[512];
  for (const auto& g : groups) {
    os << "group " << g.name << ": " << g.dim << " floats" << (g.noisy ? " (with sensor noise)" : "")
       << (g.note.empty() ? "" : "  [" + g.note + "]") << "\n";
    std::snprintf(line, sizeof line, "  %-20s %7s %6s %7s %7s  %s\n", "term", "offset", "size", "scale", "noise",
                  "what");
    os << line;
    int offset = 0;
    for (const auto& t : g.terms) {
      std::snprintf(line, sizeof line, "  %-20s %7d %6d %7.3g %7.3g  %s\n", t.name.c_str(), offset, t.dim, t.scale,
                    g.noisy ? t.noise : 0.0, t.what.c_str());
      os << line;
      offset += t.dim;
    }
    os << "\n";
  }
  return os.str();
}

void ObsLayout::DescribeGroup(const std::string& name, TaskPolicyFields* fields) const {
  const ObsGroup& g = group(name);
  fields->obs_dim = g.dim;
  fields->obs_noisy = g.noisy;
  fields->obs_terms.clear();
  int offset = 0;
  for (const auto& t : g.terms) {
    fields->obs_terms.push_back({t.name, offset, t.dim, t.scale, g.noisy ? t.noise : 0.0, t.what});
    offset += t.dim;
  }
}

}  // namespace mimicpool
