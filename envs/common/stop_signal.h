// Ctrl-C (SIGINT) and SIGTERM as a request to stop long work at the next safe point (a finished step or
// sample), so that what is done is kept. Scoped: the previous handlers come back on destruction.
#pragma once

#include <csignal>

namespace mimicpool {

class StopOnSignal {
 public:
  StopOnSignal();
  ~StopOnSignal();
  StopOnSignal(const StopOnSignal&) = delete;
  StopOnSignal& operator=(const StopOnSignal&) = delete;
  // Whether a signal arrived since the (innermost) StopOnSignal was made.
  static bool requested();

 private:
  void (*old_int_)(int);
  void (*old_term_)(int);
};

}  // namespace mimicpool
