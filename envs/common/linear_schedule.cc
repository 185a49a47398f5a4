#include "envs/common/linear_schedule.h"

#include <vector>

#include "envs/common/error.h"

namespace mimicpool {

double LinearSchedule::At(long step) const {
  if (step <= from || to <= from) return step < to ? start : end;
  if (step >= to) return end;
  return start + (end - start) * static_cast<double>(step - from) / static_cast<double>(to - from);
}

LinearSchedule GetSchedule(const ConfigSection& s, const char* key, LinearSchedule fallback) {
  const std::vector<double> v =
      s.GetDoubles(key, std::vector<double>{fallback.start, fallback.end, double(fallback.from), double(fallback.to)});
  if (v.size() != 4 || v[2] < 0 || v[3] < v[2])
    throw Error(s.Where(key) + ": expected [START, END, FROM_STEP, TO_STEP] with 0 <= FROM_STEP <= TO_STEP");
  return {v[0], v[1], static_cast<long>(v[2]), static_cast<long>(v[3])};
}

LinearSchedule GetShareSchedule(const ConfigSection& s, const char* key, LinearSchedule fallback) {
  const LinearSchedule l = GetSchedule(s, key, fallback);
  for (double v : {l.start, l.end})
    if (!(v >= 0 && v <= 1)) throw Error(s.Where(key) + ": expected START and END in [0, 1]");
  return l;
}

}  // namespace mimicpool
