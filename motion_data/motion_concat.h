// Clips played back to back as one: a teleoperation session made of takes (scripts/teleop_session.sh). Each clip
// is moved so that it starts where the previous one ended (root x, y and heading), and a blend of `blend_s`
// seconds joins the last pose of one to the first pose of the next (smoothstep on the root height and
// orientation and on every joint), as an operator's stream goes from one motion to the next.
#pragma once

#include <string>
#include <vector>

#include "motion_data/motion_clip.h"

namespace mimicpool {

// The clips joined in order, at the first clip's frame rate (the others are resampled to it). Throws naming the
// clip when the clips' joint counts differ; `blend_s` >= 0 (0: the next clip's first frame follows directly).
MotionClip ConcatenateClips(const std::vector<MotionClip>& clips, double blend_s, const std::string& name);

}  // namespace mimicpool
