#include "motion_data/g1_csv.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "envs/common/error.h"

namespace fs = std::filesystem;

namespace mimicpool {

MotionClip ReadG1Csv(const std::string& path, double fps, int num_joints) {
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open (missing or unreadable)");
  const int columns = 7 + num_joints;
  MotionClip clip;
  clip.name = fs::path(path).stem().string();
  clip.fps = fps;
  clip.source = path;
  std::string line;
  int line_no = 0;
  std::vector<double> row(columns);
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;  // blank lines (e.g. at the end)
    int col = 0;
    const char* p = line.c_str();
    while (true) {
      while (*p == ' ' || *p == '\t') ++p;
      char* end = nullptr;
      errno = 0;
      const double v = std::strtod(p, &end);
      if (end == p) {
        std::string token(p, std::min<size_t>(std::strcspn(p, ","), 20));
        throw Error(path + ":" + std::to_string(line_no) + ": column " + std::to_string(col + 1) + ": expected a number, got '" +
                    token + "'");
      }
      // nan, inf and values beyond a double (1e400 reads as inf) are refused here, with their place.
      if (!std::isfinite(v))
        throw Error(path + ":" + std::to_string(line_no) + ": column " + std::to_string(col + 1) +
                    ": not a finite number ('" + std::string(p, std::min<size_t>(std::strcspn(p, ","), 24)) + "')");
      if (col < columns) row[col] = v;
      ++col;
      p = end;
      while (*p == ' ' || *p == '\t') ++p;
      if (*p == ',') {
        ++p;
        continue;
      }
      if (*p == '\0') break;
      throw Error(path + ":" + std::to_string(line_no) + ": column " + std::to_string(col) + ": unexpected text '" +
                  std::string(p, std::min<size_t>(std::strlen(p), 20)) + "' after a number");
    }
    if (col != columns)
      throw Error(path + ":" + std::to_string(line_no) + ": expected " + std::to_string(columns) +
                  " comma-separated numbers (root xyz, quaternion xyzw, " + std::to_string(num_joints) +
                  " joints), got " + std::to_string(col));
    clip.root_pos.insert(clip.root_pos.end(), row.begin(), row.begin() + 3);
    // File: x y z w (w last) -> mimicpool: w x y z.
    clip.root_quat.insert(clip.root_quat.end(), {row[6], row[3], row[4], row[5]});
    clip.joint_pos.insert(clip.joint_pos.end(), row.begin() + 7, row.end());
  }
  if (clip.num_frames() == 0) throw Error(path + ": empty file (no frames)");
  if (clip.num_frames() < 2) throw Error(path + ": only one frame; a clip needs at least 2");
  return clip;
}

std::vector<std::string> ExpandInputs(const std::vector<std::string>& inputs, const std::string& extension) {
  std::vector<std::string> files;
  for (const std::string& in : inputs) {
    if (!fs::exists(in)) throw Error(in + ": no such file or folder");
    if (fs::is_directory(in)) {
      std::vector<std::string> found;
      for (const auto& e : fs::recursive_directory_iterator(in))
        if (e.is_regular_file() && e.path().extension() == extension) found.push_back(e.path().string());
      std::sort(found.begin(), found.end());
      if (found.empty()) throw Error(in + ": folder holds no " + extension + " files");
      files.insert(files.end(), found.begin(), found.end());
    } else {
      files.push_back(in);
    }
  }
  return files;
}

}  // namespace mimicpool
