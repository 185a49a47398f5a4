// Derived kinematics of a clip: resampling to the control rate, forward kinematics with the robot model,
// and velocities by finite differences.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "envs/robot/robot.h"
#include "motion_data/byte_record.h"
#include "motion_data/motion_clip.h"

namespace mimicpool {

struct KinematicsOptions {
  double fps = 50.0;  // rate of the derived frames (the control rate)
  // Velocities are central differences of the resampled frames (one-sided at the ends). With a window
  // w > 1 (odd) they are then averaged over w frames (a centred moving average, shrunk at the ends),
  // which tames the noise that differentiating retargeted mocap amplifies.
  int velocity_smoothing = 1;
};

// The velocity at frame f of a series x(frame, column) of n frames at rate fps, dim columns: central differences
// (one-sided at the ends) averaged over `window` frames (centred, shrunk at the ends), which tames the noise that
// differentiating retargeted mocap amplifies.
template <class Series>
void SmoothedVelocity(const Series& x, int n, int dim, double fps, int window, int f, double* out) {
  const int h = window > 1 ? window / 2 : 0;
  const int lo = f - h < 0 ? 0 : f - h, hi = f + h > n - 1 ? n - 1 : f + h;
  for (int c = 0; c < dim; ++c) out[c] = 0;
  for (int g = lo; g <= hi; ++g) {
    const int a = g > 0 ? g - 1 : 0, b = g < n - 1 ? g + 1 : n - 1;
    const double scale = b > a ? fps / (b - a) : 0.0;
    for (int c = 0; c < dim; ++c) out[c] += (x(b, c) - x(a, c)) * scale;
  }
  for (int c = 0; c < dim; ++c) out[c] /= hi - lo + 1;
}

// A per-frame series quantised to int16 per column over the clip's own range: value = offset + step * q, with
// step = range / 65534 (a joint's 3 rad: 0.05 mrad; a key point's 2 m: 0.03 mm). Half the bytes of float32.
// A view into its clip's record (ClipKinematics::storage).
struct QuantizedSeries {
  int rows = 0, cols = 0;
  ArrayView<int16_t> values;          // (rows, cols)
  ArrayView<float> offset, step;      // (cols)
  // Appends the series of x (rows, cols) to a clip record.
  static void Write(const std::vector<double>& x, int rows, int cols, ByteWriter* out);
  static QuantizedSeries Read(ByteReader* in, const char* field);
  double at(int row, int col) const {  // in double: float arithmetic would round to 1e-7 of the offset
    return static_cast<double>(offset[col]) + static_cast<double>(step[col]) * values[static_cast<size_t>(row) * cols + col];
  }
  // Every column at (1 - s) row r0 + s row r1, into out (cols values).
  void Interpolate(int r0, int r1, double s, double* out) const {
    const int16_t* a = values.data() + static_cast<size_t>(r0) * cols;
    const int16_t* b = values.data() + static_cast<size_t>(r1) * cols;
    for (int c = 0; c < cols; ++c)
      out[c] = static_cast<double>(offset[c]) + static_cast<double>(step[c]) * ((1 - s) * a[c] + s * b[c]);
  }
  size_t bytes() const { return values.size() * sizeof(int16_t) + (offset.size() + step.size()) * sizeof(float); }
};

// What the library keeps of one clip at a uniform rate, row-major per frame: the root (float32), and the joint
// angles, the key points and the feet's soles quantised (QuantizedSeries): 168 bytes a frame for the G1, so that
// 40 hours of motion take 1.2 GB. The rest is derived when asked (MotionLibrary::Query): the joint velocities from
// the neighbouring frames, the body positions by forward kinematics of the interpolated pose. Body orientations
// and velocities are not kept: no reward, observation or metric reads them.
// The arrays are views into one flat record (byte_record.h) that `storage` keeps alive: the clip's own buffer,
// or the library file that the processes of a machine share (library_store.h).
// Points are the robot config's key points (bodies or sites). Quaternions are w-first.
struct ClipKinematics {
  double fps = 0;
  int num_frames = 0, num_joints = 0, num_points = 0, num_feet = 0;
  int velocity_smoothing = 1;           // KinematicsOptions::velocity_smoothing, applied by JointVelocity
  ArrayView<float> root_pos;            // (N, 3) m
  ArrayView<float> root_quat;           // (N, 4)
  ArrayView<float> root_lin_vel_w;      // (N, 3) m/s
  ArrayView<float> root_ang_vel_w;      // (N, 3) rad/s
  QuantizedSeries joint_pos;            // (N, J) rad
  QuantizedSeries point_rel;            // (N, K x 3) m: each key point minus the root position (world axes)
  QuantizedSeries foot_lowest_z;        // (N, F) m, world z of each foot's lowest collision point (the sole)
  std::shared_ptr<const void> storage;  // what the views point into
  double duration() const { return num_frames > 1 ? (num_frames - 1) / fps : 0.0; }
  size_t bytes() const;
  // rad/s at frame f (J values): central differences of the joint angles (one-sided at the ends), averaged over
  // velocity_smoothing frames (centred, shrunk at the ends).
  void JointVelocity(int f, double* out) const;
  // Reads one clip record (WriteClipRecord) whose bytes `storage` owns; the shapes are checked against each other.
  static ClipKinematics Read(ByteReader* in, std::shared_ptr<const void> storage);
};

// The raw clip resampled to `fps` by interpolation (linear for positions and joints, slerp for the root).
// Frames at k / fps for k = 0 .. ceil(duration * fps): a clip whose length is not a whole number of
// output frames gets its last source frame held to the next frame time (less than one frame longer).
MotionClip ResampleClip(const MotionClip& clip, double fps);

// Resamples and derives, appending the clip's record to `out`. The clip's joints must be in the robot's joint order.
void WriteClipRecord(const Robot& robot, const MotionClip& clip, const KinematicsOptions& options, ByteWriter* out);
// The same, as a clip that owns its record.
ClipKinematics DeriveKinematics(const Robot& robot, const MotionClip& clip, const KinematicsOptions& options);

// World positions (N, nbody-1, 3) of all bodies at the clip's own frames (no resampling), double.
std::vector<double> BodyPositions(const Robot& robot, const MotionClip& clip);

// Puts frame `f` of a raw clip into d->qpos (root pose + joints; other qpos left as they are).
void SetClipPose(const Robot& robot, const MotionClip& clip, int f, mjData* d);

}  // namespace mimicpool
