#include "motion_data/split_rule.h"

#include <fnmatch.h>

#include <filesystem>
#include <fstream>
#include <map>

#include "envs/common/error.h"

namespace mimicpool {

std::vector<std::string> AssignSplits(const SplitRule& rule, const std::vector<std::string>& files) {
  if (rule.default_split.empty()) throw Error("--split: expected a split name, got an empty one");
  std::vector<std::string> split(files.size(), rule.default_split);
  std::map<std::string, std::vector<size_t>> by_stem;  // a name may occur in two folders
  for (size_t i = 0; i < files.size(); ++i) by_stem[std::filesystem::path(files[i]).stem().string()].push_back(i);
  for (const std::string& pattern : rule.test_patterns) {
    int matched = 0;
    for (const auto& [stem, indices] : by_stem) {
      if (fnmatch(pattern.c_str(), stem.c_str(), 0) != 0) continue;
      for (size_t i : indices) split[i] = "test";
      ++matched;
    }
    if (matched == 0) throw Error("--test '" + pattern + "': matches none of the " + std::to_string(files.size()) +
                                  " input files (patterns match the file name without folder or extension)");
  }
  if (rule.test_list.empty()) return split;
  std::ifstream in(rule.test_list);
  if (!in) throw Error(rule.test_list + ": cannot open the test list");
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    const size_t a = line.find_first_not_of(" \t\r");
    if (a == std::string::npos) continue;
    const size_t b = line.find_last_not_of(" \t\r");
    const std::string stem = std::filesystem::path(line.substr(a, b - a + 1)).stem().string();
    const auto it = by_stem.find(stem);
    if (it == by_stem.end())
      throw Error(rule.test_list + ":" + std::to_string(number) + ": '" + stem +
                  "' names none of the input files (expected a file name, with or without its folder and extension)");
    for (size_t i : it->second) split[i] = "test";
  }
  return split;
}

}  // namespace mimicpool
