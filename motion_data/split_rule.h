// Which split each input file's clip joins, decided by its file name: the test takes named by a list file or
// by shell patterns, every other file the default split. Used by `motion import` and `motion retarget`, so a
// folder of mocap becomes one dataset with its held-out takes marked.
#pragma once

#include <string>
#include <vector>

namespace mimicpool {

struct SplitRule {
  std::string default_split = "train";
  std::vector<std::string> test_patterns;  // fnmatch patterns on the file name without folder or extension
  std::string test_list;                   // a file: one name per line (extension optional), '#' comments
};

// The split of each of `files` ("test" or rule.default_split). Throws naming the list file and line when a
// listed name matches none of the files (a typo would otherwise train on a test take), and when a pattern
// matches none.
std::vector<std::string> AssignSplits(const SplitRule& rule, const std::vector<std::string>& files);

}  // namespace mimicpool
