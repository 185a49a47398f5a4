#include "motion_data/retarget/bvh.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "envs/common/error.h"

namespace mimicpool {
namespace {

// Whitespace-separated tokens with their line numbers, for the HIERARCHY block.
class Tokens {
 public:
  Tokens(const std::string& text, std::string source) : text_(text), source_(std::move(source)) {}

  bool AtEnd() {
    SkipSpace();
    return pos_ >= text_.size();
  }
  // The next token, or "" at the end of the text.
  std::string Next() {
    SkipSpace();
    const size_t start = pos_;
    while (pos_ < text_.size() && !std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
    token_line_ = line_;
    return text_.substr(start, pos_ - start);
  }
  std::string Expect(const std::string& what) {
    std::string t = Next();
    if (t.empty()) Fail("expected " + what + ", got the end of the file");
    return t;
  }
  void ExpectToken(const std::string& token) {
    const std::string t = Expect("'" + token + "'");
    if (t != token) Fail("expected '" + token + "', got '" + t + "'");
  }
  double Number(const std::string& what) {
    const std::string t = Expect(what);
    char* end = nullptr;
    const double v = std::strtod(t.c_str(), &end);
    if (end == t.c_str() || *end != '\0') Fail("expected " + what + " (a number), got '" + t + "'");
    if (!std::isfinite(v)) Fail(what + " is not finite ('" + t + "')");
    return v;
  }
  // The rest of the current line (for "Frame Time: 0.0333" and joint names with spaces).
  std::string RestOfLine() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t')) ++pos_;
    const size_t start = pos_;
    while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
    token_line_ = line_;
    std::string s = text_.substr(start, pos_ - start);
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
    return s;
  }
  [[noreturn]] void Fail(const std::string& message) const {
    throw Error(source_ + ":" + std::to_string(token_line_) + ": " + message);
  }
  int line() const { return line_; }
  size_t pos() const { return pos_; }

 private:
  void SkipSpace() {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }
  const std::string& text_;
  std::string source_;
  size_t pos_ = 0;
  int line_ = 1, token_line_ = 1;
};

BvhChannel ParseChannel(Tokens& t) {
  const std::string c = t.Expect("a channel name");
  static const char* kNames[] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};
  for (int k = 0; k < 6; ++k)
    if (c == kNames[k]) return static_cast<BvhChannel>(k);
  t.Fail("expected a channel (Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation), got '" + c + "'");
}

// Reads one joint's body "{ OFFSET ... [CHANNELS ...] (JOINT ...|End Site ...)* }" after its name.
void ParseJoint(Tokens& t, BvhClip* clip, const std::string& name, int parent, bool end_site) {
  const int index = static_cast<int>(clip->joints.size());
  BvhJoint j;
  j.name = name;
  j.parent = parent;
  j.end_site = end_site;
  j.first_channel = clip->num_channels;
  clip->joints.push_back(j);
  t.ExpectToken("{");
  t.ExpectToken("OFFSET");
  for (int k = 0; k < 3; ++k) clip->joints[index].offset[k] = t.Number("OFFSET value " + std::to_string(k + 1));
  bool channels_seen = false;
  while (true) {
    const std::string key = t.Expect("CHANNELS, JOINT, End Site or '}' in joint '" + name + "'");
    if (key == "}") break;
    if (key == "CHANNELS") {
      if (end_site) t.Fail("an End Site has no CHANNELS");
      if (channels_seen) t.Fail("a second CHANNELS line in joint '" + name + "'");
      channels_seen = true;
      const double n = t.Number("the channel count");
      if (n != 3 && n != 6) t.Fail("expected 3 or 6 channels, got " + std::to_string(n));
      for (int k = 0; k < static_cast<int>(n); ++k) clip->joints[index].channels.push_back(ParseChannel(t));
      int rotations = 0;
      for (BvhChannel c : clip->joints[index].channels) rotations += c >= BvhChannel::kXrot;
      if (rotations != 3)
        t.Fail("joint '" + name + "' needs its three rotation channels, has " + std::to_string(rotations));
      clip->num_channels += static_cast<int>(n);
    } else if (key == "JOINT") {
      if (end_site) t.Fail("an End Site has no children");
      const std::string child = t.RestOfLine();
      if (child.empty()) t.Fail("expected a joint name after JOINT");
      ParseJoint(t, clip, child, index, false);
    } else if (key == "End") {
      if (end_site) t.Fail("an End Site has no children");
      t.ExpectToken("Site");
      ParseJoint(t, clip, name + "_end", index, true);
    } else {
      t.Fail("unknown keyword '" + key + "' in joint '" + name + "' (expected CHANNELS, JOINT, End Site or '}')");
    }
  }
  if (!end_site && !channels_seen) t.Fail("joint '" + name + "' has no CHANNELS line");
}

// Row-major rotation about axis k (0 x, 1 y, 2 z) by `deg` degrees.
void AxisRotation(int k, double deg, double* r) {
  const double a = deg * M_PI / 180, c = std::cos(a), s = std::sin(a);
  for (int i = 0; i < 9; ++i) r[i] = 0;
  const int i1 = (k + 1) % 3, i2 = (k + 2) % 3;
  r[4 * k] = 1;
  r[3 * i1 + i1] = c;
  r[3 * i1 + i2] = -s;
  r[3 * i2 + i1] = s;
  r[3 * i2 + i2] = c;
}

void MatMul(const double* a, const double* b, double* out) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
}

}  // namespace

int BvhClip::Find(const std::string& joint) const {
  for (size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == joint) return static_cast<int>(i);
  return -1;
}

BvhClip ParseBvh(const std::string& text, const std::string& source) {
  BvhClip clip;
  clip.source = source;
  Tokens t(text, source);
  if (t.AtEnd()) throw Error(source + ": empty file (expected HIERARCHY)");
  t.ExpectToken("HIERARCHY");
  t.ExpectToken("ROOT");
  const std::string root = t.RestOfLine();
  if (root.empty()) t.Fail("expected the root joint's name after ROOT");
  ParseJoint(t, &clip, root, -1, false);
  const std::string key = t.Expect("MOTION");
  if (key == "ROOT") t.Fail("a second ROOT: files with several skeletons are not supported");
  if (key != "MOTION") t.Fail("expected MOTION after the hierarchy, got '" + key + "'");
  t.ExpectToken("Frames:");
  const double frames = t.Number("the frame count");
  // The cap keeps the count an int and the frame buffer's size sane (10 M frames: 46 h at 60 fps).
  if (!(frames >= 1 && frames <= 1e7) || frames != std::floor(frames))
    t.Fail("expected a whole frame count in [1, 10000000], got " + std::to_string(frames));
  t.ExpectToken("Frame");
  t.ExpectToken("Time:");
  clip.frame_time = t.Number("the frame time (s)");
  if (!(clip.frame_time > 0 && clip.frame_time <= 10))
    t.Fail("expected a frame time in (0, 10] s, got " + std::to_string(clip.frame_time));
  clip.num_frames = static_cast<int>(frames);

  // One frame per line, exactly num_channels numbers each.
  const size_t start = t.pos();
  int line_no = t.line();
  std::istringstream rows(text.substr(start));
  std::string line;
  std::getline(rows, line);  // the rest of the Frame Time line
  // Reserved for what the text can hold (each value takes two bytes at least), not what the header claims.
  clip.values.reserve(std::min(static_cast<size_t>(clip.num_frames) * clip.num_channels, text.size() / 2 + 1));
  int frame = 0;
  while (frame < clip.num_frames && std::getline(rows, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const char* p = line.c_str();
    int count = 0;
    while (true) {
      while (*p == ' ' || *p == '\t' || *p == '\r') ++p;
      if (*p == '\0') break;
      char* end = nullptr;
      const double v = std::strtod(p, &end);
      if (end == p || (*end != '\0' && !std::isspace(static_cast<unsigned char>(*end))))
        throw Error(source + ":" + std::to_string(line_no) + ": frame " + std::to_string(frame + 1) + ", value " +
                    std::to_string(count + 1) + ": expected a number, got '" +
                    std::string(p, std::min<size_t>(20, std::strlen(p))) + "'");
      if (!std::isfinite(v))
        throw Error(source + ":" + std::to_string(line_no) + ": frame " + std::to_string(frame + 1) + ", value " +
                    std::to_string(count + 1) + " is not finite");
      if (count < clip.num_channels) clip.values.push_back(v);
      ++count;
      p = end;
    }
    if (count != clip.num_channels)
      throw Error(source + ":" + std::to_string(line_no) + ": frame " + std::to_string(frame + 1) + " has " +
                  std::to_string(count) + " values, expected " + std::to_string(clip.num_channels) +
                  " (the channel count of the hierarchy)");
    ++frame;
  }
  if (frame < clip.num_frames)
    throw Error(source + ":" + std::to_string(line_no) + ": truncated MOTION block: expected " +
                std::to_string(clip.num_frames) + " frames (Frames:), got " + std::to_string(frame));
  while (std::getline(rows, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") != std::string::npos)
      throw Error(source + ":" + std::to_string(line_no) +
                  ": more frame data than Frames: " + std::to_string(clip.num_frames) + " announces");
  }
  return clip;
}

BvhClip ReadBvh(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open (missing or unreadable)");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ParseBvh(ss.str(), path);
}

void BvhLocalRotation(const BvhJoint& joint, const double* row, double* r) {
  double acc[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, axis[9], tmp[9];
  for (size_t c = 0; c < joint.channels.size(); ++c) {
    const BvhChannel ch = joint.channels[c];
    if (ch < BvhChannel::kXrot) continue;
    AxisRotation(static_cast<int>(ch) - static_cast<int>(BvhChannel::kXrot), row[joint.first_channel + c], axis);
    MatMul(acc, axis, tmp);
    std::copy(tmp, tmp + 9, acc);
  }
  std::copy(acc, acc + 9, r);
}

void BvhForward(const BvhClip& clip, const double* row, BvhPose* pose) {
  const size_t n = clip.joints.size();
  pose->pos.resize(3 * n);
  pose->rot.resize(9 * n);
  for (size_t i = 0; i < n; ++i) {
    const BvhJoint& j = clip.joints[i];
    double t[3] = {j.offset[0], j.offset[1], j.offset[2]};
    for (size_t c = 0; c < j.channels.size(); ++c)
      if (j.channels[c] < BvhChannel::kXrot) t[static_cast<int>(j.channels[c])] = row[j.first_channel + c];
    double local[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    if (!j.end_site) BvhLocalRotation(j, row, local);
    double* p = pose->pos.data() + 3 * i;
    double* r = pose->rot.data() + 9 * i;
    if (j.parent < 0) {
      std::copy(t, t + 3, p);
      std::copy(local, local + 9, r);
      continue;
    }
    const double* pp = pose->pos.data() + 3 * j.parent;
    const double* pr = pose->rot.data() + 9 * j.parent;
    for (int a = 0; a < 3; ++a) p[a] = pp[a] + pr[3 * a] * t[0] + pr[3 * a + 1] * t[1] + pr[3 * a + 2] * t[2];
    MatMul(pr, local, r);
  }
}

}  // namespace mimicpool
