#include "envs/common/progress.h"

#include <cstdio>
#include <unistd.h>

namespace mimicpool {

std::string FormatDuration(double s) {
  char buf[32];
  if (s < 60) {
    std::snprintf(buf, sizeof buf, "%.1fs", s);
  } else if (s < 3600) {
    std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s) / 3600, (static_cast<int>(s) % 3600) / 60);
  }
  return buf;
}

Progress::Progress(std::string what, int64_t total, std::string unit)
    : what_(std::move(what)), unit_(std::move(unit)), total_(total),
      start_(std::chrono::steady_clock::now()), last_print_(start_), tty_(isatty(2)) {}

double Progress::ElapsedSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::Update(int64_t done) {
  done_ = done;
  const auto now = std::chrono::steady_clock::now();
  // A terminal gets a live line 4x a second; a log file one line every 10 s.
  const double every = tty_ ? 0.25 : 10.0;
  if (std::chrono::duration<double>(now - last_print_).count() >= every) {
    last_print_ = now;
    Print(false);
  }
}

void Progress::Finish() { Print(true); }

void Progress::Print(bool final_line) {
  const double t = ElapsedSeconds();
  const double rate = t > 0 ? done_ / t : 0.0;
  if (final_line) {
    std::fprintf(stderr, "%s%s: %lld %s in %s (%.1f %s/s)\n", tty_ ? "\r\033[K" : "", what_.c_str(),
                 static_cast<long long>(done_), unit_.c_str(), FormatDuration(t).c_str(), rate, unit_.c_str());
    return;
  }
  const double eta = rate > 0 && total_ > 0 ? (total_ - done_) / rate : 0.0;
  std::fprintf(stderr, "%s%s: %lld/%lld %s, %.1f %s/s, ETA %s%s", tty_ ? "\r\033[K" : "", what_.c_str(),
               static_cast<long long>(done_), static_cast<long long>(total_), unit_.c_str(), rate,
               unit_.c_str(), FormatDuration(eta).c_str(), tty_ ? "" : "\n");
  std::fflush(stderr);
}

}  // namespace mimicpool
