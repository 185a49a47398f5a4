// The per-clip verdicts of the sim-to-data filter (`mimicpool clean`) and their summary: one CSV row per
// clip, written as a journal while the job runs (restart skips the clips it holds), then as report.csv
// with summary.json. Torch-free so that `mimicpool motion merge` can join the reports of shards.
#pragma once

#include <string>
#include <vector>

#include "motion_data/motion_clip.h"

namespace mimicpool {

struct CleanRow {
  int index = 0;               // clip index in the input dataset
  std::string clip, split, label;
  int frames = 0;              // frames played (at the control rate)
  double duration_s = 0;
  bool kept = false;
  int fail_frame = -1;         // first frame whose mean body error exceeded the threshold (-1: none)
  double fail_time_s = -1, fail_error_m = 0;
  double e_g_mpjpe_mm = 0, e_mpjpe_mm = 0, e_vel_mm_per_frame = 0, e_acc_mm_per_frame2 = 0;
};

std::string CleanCsvHeader();
std::string FormatCleanRow(const CleanRow& row);
// Reads rows; errors name the file and line. With `journal`, a damaged last line (a job killed while
// writing it) is dropped instead of being an error.
std::vector<CleanRow> ReadCleanRows(const std::string& path, bool journal = false);

// What the summary says besides the rows.
struct CleanMeta {
  std::string input, output, policy, shard = "1/1";
  double threshold_m = 0.5;
};
// Clips and hours kept and dropped, the verdicts per ground-truth label, metrics of the kept clips.
std::string CleanSummaryJson(const std::vector<CleanRow>& rows, const CleanMeta& meta);
std::string CleanSummaryText(const std::vector<CleanRow>& rows);
// report.csv (rows sorted by index) and summary.json in `dir`, each written atomically.
void WriteCleanReport(const std::string& dir, std::vector<CleanRow> rows, const CleanMeta& meta);
CleanMeta ReadCleanMeta(const std::string& summary_json_path);

// The clips of `in` whose rows say kept, in the input's order.
MotionDataset KeptClips(const MotionDataset& in, const std::vector<CleanRow>& rows);

}  // namespace mimicpool
