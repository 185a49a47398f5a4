// The list of tasks: `[task] name = "..."` picks one. Adding a task is one line here (and its folder).
#include <functional>

#include "envs/common/error.h"
#include "envs/tasks/amo/amo_task.h"
#include "envs/tasks/stand/stand_task.h"
#include "envs/tasks/task.h"
#include "envs/tasks/tracking/tracking_task.h"

namespace mimicpool {
namespace {

struct TaskEntry {
  const char* name;
  const char* what;
  bool plays_clips;  // eval plays its reference clips (else it evaluates commands)
  std::shared_ptr<Task> (*make)(const Config& config, const TaskOptions& options);
};

const TaskEntry kTasks[] = {
    {"tracking", "whole-body motion tracking of reference clips (TWIST's teacher and student)", true, MakeTrackingTask},
    {"stand", "hold the default pose under pushes (the smallest task)", false, MakeStandTask},
    {"amo", "AMO's lower policy: velocity, torso orientation and height commands, arms from motion data", false,
     MakeAmoTask},
};

const TaskEntry& Find(const Config& config) {
  const std::string name = TaskName(config);
  for (const TaskEntry& e : kTasks)
    if (name == e.name) return e;
  std::string known;
  for (const TaskEntry& e : kTasks) known += std::string(known.empty() ? "" : ", ") + e.name;
  throw Error(config.Section("task").Where("name") + ": no task \"" + name + "\" (tasks: " + known + ")");
}

}  // namespace

std::string TaskName(const Config& config) { return config.Section("task").GetString("name", "tracking"); }

std::shared_ptr<Task> MakeTask(const Config& config, const TaskOptions& options) {
  return Find(config).make(config, options);
}

void ParseTaskSections(const Config& config) {
  TaskOptions o;
  o.load_motions = false;
  Find(config).make(config, o);
}

bool TaskPlaysClips(const Config& config) { return Find(config).plays_clips; }

std::vector<std::string> TaskNames() {
  std::vector<std::string> names;
  for (const TaskEntry& e : kTasks) names.push_back(e.name);
  return names;
}

}  // namespace mimicpool
