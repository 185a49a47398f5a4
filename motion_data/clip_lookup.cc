#include "motion_data/clip_lookup.h"

#include <algorithm>

#include "envs/common/error.h"

namespace mimicpool {

int FindClipByName(const MotionLibrary& lib, const std::string& name, const std::string& what,
                   const std::string& where) {
  for (int c = 0; c < lib.num_clips(); ++c)
    if (lib.info(c).name == name) return c;
  std::string some;
  for (int c = 0; c < std::min(lib.num_clips(), 6); ++c) some += (c ? ", " : "") + lib.info(c).name;
  if (lib.num_clips() > 6) some += ", ...";
  throw Error(what + ": no such clip in " + where + " (" + std::to_string(lib.num_clips()) + " clips: " + some +
              "; `mimicpool motion info` lists them)");
}

}  // namespace mimicpool
