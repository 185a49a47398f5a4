#include "envs/mujoco/mj_util.h"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>

#include "envs/common/error.h"

namespace mimicpool {
namespace internal {
GuardContext& ThreadGuard() {
  thread_local GuardContext ctx;
  return ctx;
}
}  // namespace internal

namespace {
std::atomic<long> g_warnings{0};
std::mutex g_warning_mutex;
std::string g_last_warning;
constexpr long kMaxPrintedWarnings = 10;

void OnMujocoError(const char* msg) {
  internal::GuardContext& ctx = internal::ThreadGuard();
  std::snprintf(ctx.message, sizeof ctx.message, "MuJoCo error: %s", msg);
  if (ctx.jump) std::longjmp(*ctx.jump, 1);
  // Outside a guarded call there is no safe way back: report and stop with an error status rather than
  // MuJoCo's silent exit.
  std::fprintf(stderr, "mimicpool: %s (outside a guarded MuJoCo call; stopping)\n", ctx.message);
  std::fflush(stderr);
  std::_Exit(3);
}

void OnMujocoWarning(const char* msg) {
  const long n = ++g_warnings;
  {
    std::lock_guard<std::mutex> lock(g_warning_mutex);
    g_last_warning = msg;
  }
  if (n <= kMaxPrintedWarnings) {
    std::fprintf(stderr, "mimicpool: MuJoCo warning: %s%s\n", msg,
                 n == kMaxPrintedWarnings ? " (further warnings are counted, not printed)" : "");
  }
}
}  // namespace

void InstallMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = OnMujocoError;
    mju_user_warning = OnMujocoWarning;
  });
}

ModelPtr LoadModel(const std::string& path) {
  InstallMujocoHandlers();
  if (!std::filesystem::exists(path)) throw Error(path + ": MJCF file not found");
  char err[1024] = {0};
  mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
  if (!m) throw Error(path + ": cannot load MJCF: " + (err[0] ? err : "unknown MuJoCo error"));
  return ModelPtr(m);
}

ModelPtr LoadModelFromString(const std::string& xml, const std::string& name) {
  InstallMujocoHandlers();
  auto vfs = std::make_unique<mjVFS>();  // about 2 MB: too large for the stack
  mj_defaultVFS(vfs.get());
  const std::string file = "model.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), file.c_str(), static_cast<int>(xml.size())) != 0)
    throw Error(name + ": cannot create an in-memory file for the MJCF text");
  std::memcpy(vfs->filedata[vfs->nfile - 1], xml.data(), xml.size());
  char err[1024] = {0};
  mjModel* m = mj_loadXML(file.c_str(), vfs.get(), err, sizeof err);
  mj_deleteVFS(vfs.get());
  if (!m) throw Error(name + ": cannot load MJCF: " + (err[0] ? err : "unknown MuJoCo error"));
  return ModelPtr(m);
}

ModelPtr CopyModel(const mjModel* m) {
  mjModel* copy = mj_copyModel(nullptr, m);
  if (!copy) throw Error("mj_copyModel failed (out of memory?)");
  return ModelPtr(copy);
}

DataPtr MakeData(const mjModel* m) {
  InstallMujocoHandlers();
  mjData* d = mj_makeData(m);
  if (!d) throw Error("mj_makeData failed (out of memory?)");
  return DataPtr(d);
}

size_t DataBytes(const mjModel* m) {
  return sizeof(mjData) + static_cast<size_t>(m->nbuffer) + static_cast<size_t>(m->nstack) * sizeof(mjtNum);
}

long MujocoWarningCount() { return g_warnings.load(); }

std::string LastMujocoWarning() {
  std::lock_guard<std::mutex> lock(g_warning_mutex);
  return g_last_warning;
}

bool PhysicsDiverged(const mjModel* m, const mjData* d) {
  if (d->warning[mjWARN_BADQACC].number > 0 || d->warning[mjWARN_BADQPOS].number > 0 ||
      d->warning[mjWARN_BADQVEL].number > 0)
    return true;
  for (int i = 0; i < m->nq; ++i)
    if (!std::isfinite(d->qpos[i])) return true;
  for (int i = 0; i < m->nv; ++i)
    if (!std::isfinite(d->qvel[i]) || std::abs(d->qvel[i]) > 1e3) return true;
  return false;
}

void ClearWarnings(mjData* d) {
  for (int i = 0; i < mjNWARNING; ++i) {
    d->warning[i].number = 0;
    d->warning[i].lastinfo = 0;
  }
}

}  // namespace mimicpool
