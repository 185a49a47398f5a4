// Warnings of the deployment loop, to stderr: the first three of a kind, then every 100th with its count (a
// broken stream at 50 Hz must not flood the log), and counted for the summary.
#pragma once

#include <cstdio>
#include <map>
#include <string>

namespace mimicpool {

class Warnings {
 public:
  void Warn(const std::string& kind, const std::string& message) {
    const long n = ++count_[kind];
    if (n <= 3 || n % 100 == 0)
      std::fprintf(stderr, "serve: warning (%s, #%ld): %s\n", kind.c_str(), n, message.c_str());
  }
  long count(const std::string& kind) const {
    const auto it = count_.find(kind);
    return it == count_.end() ? 0 : it->second;
  }

 private:
  std::map<std::string, long> count_;
};

}  // namespace mimicpool
