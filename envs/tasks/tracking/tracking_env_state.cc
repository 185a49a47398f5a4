// TrackingEnv's state save and load (EnvPool::SaveState/LoadState: exact resume of a training run).
#include <sstream>

#include "envs/common/error.h"
#include "envs/common/state_archive.h"
#include "envs/tasks/tracking/tracking_env.h"

namespace mimicpool {

void TrackingEnv::SerializeState(StateArchive& ar) {
  mjData* d = data_.get();
  ar.Array(d->qpos, model_->nq);
  ar.Array(d->qvel, model_->nv);
  ar.Array(d->qacc_warmstart, model_->nv);
  ar.Array(d->ctrl, model_->nu);
  ar.Array(d->xfrc_applied, 6 * model_->nbody);
  ar.Value(d->time);
  ar.Value(clip_);
  ar.Value(queued_clip_);
  ar.Value(queued_time_);
  ar.Value(time_);
  ar.Value(start_time_);
  ar.Value(steps_);
  ar.Value(episode_return_);
  ar.Value(episode_terms_);
  uint64_t n = past_actions_.size();
  ar.Value(n);
  if (n != past_actions_.size()) throw Error("env state: action history size differs (config changed?)");
  for (auto& a : past_actions_) ar.Vector(a);
  ar.Vector(history_);
  ar.Vector(prev_foot_xy_);
  ar.Vector(air_time_);
  ar.Vector(state_.action);
  ar.Vector(state_.qd);
  ar.Value(base_push_countdown_);
  ar.Value(hand_push_countdown_);
  ar.Value(hand_push_left_);
  ar.Vector(hand_force_);
  ar.Value(physics_resets_);
  // The DR sample (re-applied on load).
  ar.Value(dr_.friction);
  ar.Value(dr_.base_mass);
  ar.Value(dr_.link_mass);
  ar.Array(dr_.base_com, 3);
  ar.Array(dr_.gravity, 3);
  ar.Vector(dr_.kp_scale);
  ar.Vector(dr_.kd_scale);
  ar.Vector(dr_.strength);
  ar.Value(dr_.delay_substeps);
}

std::string TrackingEnv::SaveState() const {
  std::ostringstream rng;
  rng << rng_;
  std::string out = rng.str() + '\n';
  StateArchive ar(&out);
  const_cast<TrackingEnv*>(this)->SerializeState(ar);  // writing does not modify
  return out;
}

void TrackingEnv::LoadState(const std::string& state) {
  const size_t newline = state.find('\n');
  if (newline == std::string::npos) throw Error("env " + std::to_string(env_index_) + " state: bad RNG state");
  std::istringstream rng(state.substr(0, newline));
  rng >> rng_;
  if (!rng) throw Error("env " + std::to_string(env_index_) + " state: bad RNG state");
  const std::string body = state.substr(newline + 1);
  StateArchive ar(body);
  SerializeState(ar);
  fill_history_ = false;
  mjData* d = data_.get();
  const std::vector<double> qd = state_.qd;
  const size_t nj = static_cast<size_t>(robot_.num_joints());
  if (history_.size() != static_cast<size_t>(cfg_.obs.history) * shared_->layout.proprio_dim || dr_.kp_scale.size() != nj ||
      dr_.kd_scale.size() != nj || dr_.strength.size() != nj || state_.action.size() != nj || qd.size() != nj ||
      hand_force_.size() != 3 * shared_->randomizer->hand_bodies().size())
    throw Error("env " + std::to_string(env_index_) + " state: sizes differ from this task config (saved with another config?)");
  shared_->randomizer->Apply(dr_, own_model_.get(), &gains_);
  // Only the previous action and joint velocities carry into the next Step; everything else it uses is
  // recomputed from the restored physics state. mj_forward rewrites the solver's warm start and
  // renormalises the root quaternion in qpos (a last-bit change), both of which the next mj_step starts
  // from: put the saved values back so the continuation is bitwise exact.
  std::vector<double> warmstart(d->qacc_warmstart, d->qacc_warmstart + model_->nv);
  std::vector<double> qpos(d->qpos, d->qpos + model_->nq);
  mj_forward(model_, d);
  std::copy(warmstart.begin(), warmstart.end(), d->qacc_warmstart);
  std::copy(qpos.begin(), qpos.end(), d->qpos);
  ReadState();
  state_.qd = qd;
}

}  // namespace mimicpool
