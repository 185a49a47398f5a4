// Progress lines for long work: done/total, rate and ETA, on stderr, at most a few times a second.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace mimicpool {

class Progress {
 public:
  Progress(std::string what, int64_t total, std::string unit);
  // Reports that `done` units are finished (absolute count); prints when enough time has passed.
  void Update(int64_t done);
  // Prints the final line with the elapsed time and mean rate.
  void Finish();
  double ElapsedSeconds() const;

 private:
  void Print(bool final_line);
  std::string what_, unit_;
  int64_t total_, done_ = 0;
  std::chrono::steady_clock::time_point start_, last_print_;
  bool tty_;
};

// "1h02m", "3m05s", "12.3s".
std::string FormatDuration(double seconds);

}  // namespace mimicpool
