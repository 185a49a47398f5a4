// A value that moves linearly between two env-step counts: the clock of the tasks' curricula (AMO's Table VI,
// the tracking task's root assist).
#pragma once

#include "envs/common/config.h"

namespace mimicpool {

// `start` up to env step `from`, `end` from step `to` on, linear between.
struct LinearSchedule {
  double start = 0, end = 0;
  long from = 0, to = 0;
  double At(long step) const;
};

// Reads `key = [START, END, FROM_STEP, TO_STEP]`; `fallback` when the key is absent. Errors name the key.
LinearSchedule GetSchedule(const ConfigSection& s, const char* key, LinearSchedule fallback);
// The same for a share (of a wrench, of the randomisation): START and END must lie in [0, 1].
LinearSchedule GetShareSchedule(const ConfigSection& s, const char* key, LinearSchedule fallback);

}  // namespace mimicpool
