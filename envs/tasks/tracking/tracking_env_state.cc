// TrackingEnv's state save and load (EnvPool::SaveState/LoadState: exact resume of a training run).

#include "envs/common/error.h"
#include "envs/common/state_archive.h"
#include "envs/tasks/tracking/tracking_env.h"

namespace mimicpool {

void TrackingEnv::SerializeState(StateArchive& ar) {
  sim_.SerializePhysics(ar);
  ar.Value(clip_);
  ar.Value(queued_clip_);
  ar.Value(queued_time_);
  ar.Value(time_);
  ar.Value(start_time_);
  ar.Value(record_.steps);
  // The clock of the assist and the randomisation curriculum, saved only when one of them reads it: with neither,
  // a state holds no clock, and loading one leaves the clock as it is (nothing reads it).
  if (cfg_.assist.enabled() || cfg_.dr.scheduled()) ar.Value(train_steps_);
  ar.Value(record_.episode_return);
  for (double& v : record_.terms) ar.Value(v);
  sim_.SerializeActions(ar);
  ar.Vector(history_);
  ar.Vector(feet_.prev_xy);
  ar.Vector(feet_.air_time);
  ar.Vector(state_.action);
  ar.Vector(state_.qd);
  SerializePushState(ar, pushes_);
  ar.Value(physics_resets_);
  SerializeDrSample(ar, dr_, cfg_.dr.foot_geometry.enabled);  // re-applied on load
}

std::string TrackingEnv::SaveState() const {
  // Writing does not modify.
  return SaveEnvState(rng_, [this](StateArchive& ar) { const_cast<TrackingEnv*>(this)->SerializeState(ar); });
}

void TrackingEnv::LoadState(const std::string& state) {
  LoadEnvState(state, env_index_, &rng_, [this](StateArchive& ar) { SerializeState(ar); });
  fill_history_ = false;
  const std::vector<double> qd = state_.qd;
  const size_t nj = static_cast<size_t>(robot_.num_joints());
  if (history_.size() != static_cast<size_t>(cfg_.obs.history) * shared_->obs.proprio_dim ||
      dr_.kp_scale.size() != nj || dr_.kd_scale.size() != nj || dr_.strength.size() != nj ||
      state_.action.size() != nj || qd.size() != nj ||
      pushes_.hand_force.size() != 3 * shared_->randomizer->hand_bodies().size())
    throw Error("env " + std::to_string(env_index_) +
                " state: sizes differ from this task config (saved with another config?)");
  shared_->randomizer->Apply(dr_, sim_.own_model(), &sim_.gains());
  sim_.set_delay_substeps(dr_.delay_substeps);
  // Only the previous action and joint velocities carry into the next Step; everything else it uses is
  // recomputed from the restored physics state.
  sim_.RestoreDerived();
  ReadState();
  state_.qd = qd;
}

}  // namespace mimicpool
