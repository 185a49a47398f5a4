// Finding a clip of a motion library by name, for the commands that play one clip (play, serve, stream).
#pragma once

#include <string>

#include "motion_data/motion_library.h"

namespace mimicpool {

// The index of the clip named `name`. Otherwise an Error "<what>: no such clip in <where> (N clips: a, b,
// ...; `mimicpool motion info` lists them)".
int FindClipByName(const MotionLibrary& lib, const std::string& name, const std::string& what,
                   const std::string& where);

}  // namespace mimicpool
