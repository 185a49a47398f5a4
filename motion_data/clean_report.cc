#include "motion_data/clean_report.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

constexpr int kColumns = 14;

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) cells.push_back(cell);
  if (!line.empty() && line.back() == ',') cells.push_back("");
  return cells;
}

}  // namespace

std::string CleanCsvHeader() {
  return "index,clip,split,label,frames,duration_s,verdict,fail_frame,fail_time_s,fail_error_m,e_g_mpjpe_mm,e_mpjpe_mm,"
         "e_vel_mm_per_frame,e_acc_mm_per_frame2";
}

std::string FormatCleanRow(const CleanRow& r) {
  char buf[256];
  std::snprintf(buf, sizeof buf, ",%d,%.3f,%s,%d,%.3f,%.4f,%.2f,%.2f,%.3f,%.3f", r.frames, r.duration_s,
                r.kept ? "kept" : "dropped", r.fail_frame, r.fail_time_s, r.fail_error_m, r.e_g_mpjpe_mm, r.e_mpjpe_mm,
                r.e_vel_mm_per_frame, r.e_acc_mm_per_frame2);
  return std::to_string(r.index) + "," + r.clip + "," + r.split + "," + r.label + buf;
}

std::vector<CleanRow> ReadCleanRows(const std::string& path, bool journal) {
  if (!fs::exists(path)) throw Error(path + ": report not found");
  const std::string text = ReadText(path);
  std::istringstream in(text);
  std::string line;
  if (!std::getline(in, line) || line != CleanCsvHeader())
    throw Error(path + ":1: expected the header '" + CleanCsvHeader() + "'");
  std::vector<CleanRow> rows;
  int number = 1;
  const bool ends_with_newline = !text.empty() && text.back() == '\n';
  while (std::getline(in, line)) {
    ++number;
    if (line.empty()) continue;
    const bool last = in.peek() == std::char_traits<char>::eof();
    const std::vector<std::string> c = SplitCsv(line);
    CleanRow r;
    bool ok = c.size() == static_cast<size_t>(kColumns) && (c[6] == "kept" || c[6] == "dropped") && (!last || ends_with_newline);
    if (ok) {
      try {
        size_t used = 0;
        r.index = std::stoi(c[0], &used);
        ok = used == c[0].size();
        r.clip = c[1];
        r.split = c[2];
        r.label = c[3];
        r.frames = std::stoi(c[4]);
        r.duration_s = std::stod(c[5]);
        r.kept = c[6] == "kept";
        r.fail_frame = std::stoi(c[7]);
        r.fail_time_s = std::stod(c[8]);
        r.fail_error_m = std::stod(c[9]);
        r.e_g_mpjpe_mm = std::stod(c[10]);
        r.e_mpjpe_mm = std::stod(c[11]);
        r.e_vel_mm_per_frame = std::stod(c[12]);
        r.e_acc_mm_per_frame2 = std::stod(c[13]);
      } catch (const std::exception&) {
        ok = false;
      }
    }
    if (!ok) {
      if (journal && last) break;  // the line being written when the job was stopped
      throw Error(path + ":" + std::to_string(number) + ": expected " + std::to_string(kColumns) +
                  " comma-separated fields (" + CleanCsvHeader() + "), got '" + line.substr(0, 80) + "'");
    }
    rows.push_back(r);
  }
  return rows;
}

std::string CleanSummaryText(const std::vector<CleanRow>& rows) {
  int kept = 0;
  double kept_s = 0, dropped_s = 0;
  std::map<std::string, std::pair<int, int>> by_label;  // label -> (kept, dropped)
  for (const CleanRow& r : rows) {
    kept += r.kept;
    (r.kept ? kept_s : dropped_s) += r.duration_s;
    auto& l = by_label[r.label.empty() ? "unlabelled" : r.label];
    (r.kept ? l.first : l.second) += 1;
  }
  char buf[256];
  std::snprintf(buf, sizeof buf, "kept %d of %zu clips (%.3f of %.3f h); dropped %zu (%.3f h)", kept, rows.size(),
                kept_s / 3600, (kept_s + dropped_s) / 3600, rows.size() - kept, dropped_s / 3600);
  std::string s = buf;
  for (const auto& [label, kd] : by_label)
    s += "\n  " + label + ": kept " + std::to_string(kd.first) + ", dropped " + std::to_string(kd.second);
  return s;
}

std::string CleanSummaryJson(const std::vector<CleanRow>& rows, const CleanMeta& meta) {
  nlohmann::json j;
  j["input"] = meta.input;
  j["output"] = meta.output;
  j["policy"] = meta.policy;
  j["shard"] = meta.shard;
  j["threshold_m"] = meta.threshold_m;
  j["criterion"] = "a clip is dropped if at any frame after the first the mean over bodies of the global "
                   "body-position error exceeds threshold_m (H2O)";
  int kept = 0;
  double kept_s = 0, dropped_s = 0, frames = 0, g = 0, l = 0, v = 0, a = 0;
  nlohmann::json labels = nlohmann::json::object();
  for (const CleanRow& r : rows) {
    const std::string label = r.label.empty() ? "unlabelled" : r.label;
    if (!labels.contains(label)) labels[label] = {{"kept", 0}, {"dropped", 0}};
    labels[label][r.kept ? "kept" : "dropped"] = labels[label][r.kept ? "kept" : "dropped"].get<int>() + 1;
    if (r.kept) {
      ++kept;
      kept_s += r.duration_s;
      // Frame-weighted over the kept clips (frames after the first carry the errors).
      const double w = std::max(0, r.frames - 1);
      frames += w;
      g += w * r.e_g_mpjpe_mm;
      l += w * r.e_mpjpe_mm;
      v += w * r.e_vel_mm_per_frame;
      a += w * r.e_acc_mm_per_frame2;
    } else {
      dropped_s += r.duration_s;
    }
  }
  j["clips"] = rows.size();
  j["kept_clips"] = kept;
  j["dropped_clips"] = static_cast<int>(rows.size()) - kept;
  j["kept_hours"] = kept_s / 3600;
  j["dropped_hours"] = dropped_s / 3600;
  j["verdicts_by_label"] = labels;
  j["kept_metrics"] = {{"e_g_mpjpe_mm", frames > 0 ? g / frames : 0.0},
                       {"e_mpjpe_mm", frames > 0 ? l / frames : 0.0},
                       {"e_vel_mm_per_frame", frames > 0 ? v / frames : 0.0},
                       {"e_acc_mm_per_frame2", frames > 0 ? a / frames : 0.0}};
  return j.dump(2);
}

void WriteCleanReport(const std::string& dir, std::vector<CleanRow> rows, const CleanMeta& meta) {
  std::sort(rows.begin(), rows.end(), [](const CleanRow& a, const CleanRow& b) { return a.index < b.index; });
  std::string csv = CleanCsvHeader() + "\n";
  for (const CleanRow& r : rows) csv += FormatCleanRow(r) + "\n";
  fs::create_directories(dir);
  WriteTextAtomically(dir + "/report.csv", csv);
  WriteTextAtomically(dir + "/summary.json", CleanSummaryJson(rows, meta));
}

CleanMeta ReadCleanMeta(const std::string& path) {
  if (!fs::exists(path)) throw Error(path + ": not found (the summary a finished clean job writes)");
  CleanMeta m;
  try {
    const nlohmann::json j = nlohmann::json::parse(ReadText(path));
    m.input = j.at("input").get<std::string>();
    m.output = j.at("output").get<std::string>();
    m.policy = j.at("policy").get<std::string>();
    m.shard = j.at("shard").get<std::string>();
    m.threshold_m = j.at("threshold_m").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": not a clean summary (" + e.what() + ")");
  }
  return m;
}

MotionDataset KeptClips(const MotionDataset& in, const std::vector<CleanRow>& rows) {
  std::map<std::string, bool> kept;
  for (const CleanRow& r : rows) kept[r.clip] = r.kept;
  MotionDataset out;
  out.format_version = in.format_version;
  out.robot = in.robot;
  out.joint_names = in.joint_names;
  for (const MotionClip& c : in.clips) {
    const auto it = kept.find(c.name);
    if (it != kept.end() && it->second) out.clips.push_back(c);
  }
  return out;
}

}  // namespace mimicpool
