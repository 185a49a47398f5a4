// MuJoCo glue: owning pointers, model loading with named errors, and MuJoCo's error/warning hooks.
//
// MuJoCo 2.2's default error handler prints and exits the process, and its default warning handler
// appends to MUJOCO_LOG.TXT in the working directory. InstallMujocoHandlers() replaces both: errors
// inside a Guarded() call return to it as a message, warnings are counted and printed (rate-limited).
#pragma once

#include <csetjmp>
#include <memory>
#include <string>

#include <mujoco/mujoco.h>

namespace mimicpool {

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};
struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using ModelPtr = std::unique_ptr<mjModel, ModelDeleter>;
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

// Installs the handlers once per process (idempotent, thread-safe).
void InstallMujocoHandlers();

// Loads an MJCF file; throws Error naming the file and MuJoCo's message on failure.
ModelPtr LoadModel(const std::string& path);
// Loads MJCF text (tests); `name` stands for the file in errors.
ModelPtr LoadModelFromString(const std::string& xml, const std::string& name);
// A deep copy (for per-env domain randomisation).
ModelPtr CopyModel(const mjModel* m);
DataPtr MakeData(const mjModel* m);

// Bytes one mjData of this model holds: the struct, its main buffer and its stack.
size_t DataBytes(const mjModel* m);

namespace internal {
struct GuardContext {
  std::jmp_buf* jump = nullptr;
  char message[512] = {0};
};
GuardContext& ThreadGuard();
}  // namespace internal

// Runs `f` (a lambda that only calls MuJoCo's C functions: no C++ objects with destructors in it).
// Returns true on success; on a MuJoCo error returns false and fills *error.
template <typename F>
bool Guarded(F&& f, std::string* error) {
  internal::GuardContext& ctx = internal::ThreadGuard();
  std::jmp_buf* previous = ctx.jump;
  std::jmp_buf here;
  ctx.jump = &here;
  if (setjmp(here) == 0) {
    f();
    ctx.jump = previous;
    return true;
  }
  ctx.jump = previous;
  if (error) *error = ctx.message;
  return false;
}

// Number of MuJoCo warnings seen by this process, and the last one.
long MujocoWarningCount();
std::string LastMujocoWarning();

// True when the state is not finite or MuJoCo flagged a bad qacc / qpos / qvel in this data.
bool PhysicsDiverged(const mjModel* m, const mjData* d);
// Clears the warning counters of `d` (after a reset).
void ClearWarnings(mjData* d);

}  // namespace mimicpool
