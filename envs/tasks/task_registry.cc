// The list of tasks: `[task] name = "..."` picks one. Adding a task is one line here (and its folder).
#include <functional>

#include "envs/common/error.h"
#include "envs/tasks/stand/stand_task.h"
#include "envs/tasks/task.h"
#include "envs/tasks/tracking/tracking_task.h"

namespace mimicpool {
namespace {

struct TaskEntry {
  const char* name;
  const char* what;
  std::shared_ptr<Task> (*make)(const Config& config, const TaskOptions& options);
};

const TaskEntry kTasks[] = {
    {"tracking", "whole-body motion tracking of reference clips (TWIST's teacher and student)", MakeTrackingTask},
    {"stand", "hold the default pose under pushes (the smallest task)", MakeStandTask},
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

std::vector<std::string> TaskNames() {
  std::vector<std::string> names;
  for (const TaskEntry& e : kTasks) names.push_back(e.name);
  return names;
}

}  // namespace mimicpool
