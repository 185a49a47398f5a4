#include "motion_data/motion_dataset.h"

#include <hdf5.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "envs/common/error.h"
#include "test_util.h"

namespace mimicpool {
namespace {

namespace fs = std::filesystem;
using ::mimicpool::testing::RunCommand;
using ::mimicpool::testing::TempDir;
using ::mimicpool::testing::WriteFile;

constexpr int kJoints = 29;  // as the G1

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("<not a mimicpool::Error: ") + e.what() + ">";
  }
  return "<no error>";
}

#define EXPECT_CONTAINS(text, part) \
  EXPECT_NE(std::string(text).find(part), std::string::npos) << "'" << (text) << "' lacks '" << (part) << "'"

MotionClip MakeClip(const std::string& name, int frames, double phase) {
  MotionClip clip;
  clip.name = name;
  clip.fps = 30;
  for (int i = 0; i < frames; ++i) {
    // Values that are not short decimals, so a lossy (e.g. float32) path would show.
    clip.root_pos.insert(clip.root_pos.end(), {0.01 * i + phase, -0.5 + std::sin(i + phase), 0.78});
    const double half = 0.05 * i + phase;
    clip.root_quat.insert(clip.root_quat.end(), {std::cos(half), 0.0, 0.0, std::sin(half)});
    for (int j = 0; j < kJoints; ++j) clip.joint_pos.push_back(std::sin(0.1 * i + j + phase) / 3.0);
  }
  return clip;
}

// Three clips whose names are deliberately not in alphabetical order (HDF5 lists groups alphabetically).
MotionDataset MakeDataset() {
  MotionDataset d;
  d.robot = "g1";
  for (int j = 0; j < kJoints; ++j) d.joint_names.push_back("joint_" + std::to_string(j));
  MotionClip walk = MakeClip("walk_01", 5, 0.25);
  walk.source = "data/walk_01.npz";
  walk.weight = 2.5;
  walk.tags = {"walk", "flat"};
  walk.split = "train";
  walk.label = kLabelFeasible;
  MotionClip run = MakeClip("b_run", 3, 1.5);
  run.source = "synth:run";
  run.weight = 0.0;
  run.tags = {};  // an empty list must round-trip
  run.split = "test";
  run.label = "";
  MotionClip jump = MakeClip("a_jump", 2, -0.75);
  jump.fps = 50;
  jump.tags = {"jump"};
  jump.label = kLabelInfeasible;
  d.clips = {walk, run, jump};
  return d;
}

void ExpectClipEq(const MotionClip& a, const MotionClip& b) {
  SCOPED_TRACE("clip " + a.name);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.fps, b.fps);
  EXPECT_EQ(a.root_pos, b.root_pos);  // bit-exact: float64 all the way
  EXPECT_EQ(a.root_quat, b.root_quat);
  EXPECT_EQ(a.joint_pos, b.joint_pos);
  EXPECT_EQ(a.source, b.source);
  EXPECT_EQ(a.weight, b.weight);
  EXPECT_EQ(a.tags, b.tags);
  EXPECT_EQ(a.split, b.split);
  EXPECT_EQ(a.label, b.label);
}

std::vector<std::string> FilesIn(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Edits a written file in place with the HDF5 C API, to build the malformed files the reader must reject.
void EditFile(const std::string& path, const std::function<void(hid_t file)>& edit) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(file, 0) << path;
  edit(file);
  ASSERT_GE(H5Fclose(file), 0);
  RestampDataset(path);  // accept the edit (the checksum would refuse it), as a user would after editing
}

void ReplaceMatrix(hid_t file, const std::string& dataset_path, hsize_t rows, hsize_t cols) {
  ASSERT_GE(H5Ldelete(file, dataset_path.c_str(), H5P_DEFAULT), 0) << dataset_path;
  const hsize_t dims[2] = {rows, cols};
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const hid_t dset =
      H5Dcreate2(file, dataset_path.c_str(), H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(dset, 0) << dataset_path;
  std::vector<double> zeros(rows * cols, 0.0);
  ASSERT_GE(H5Dwrite(dset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, zeros.data()), 0);
  H5Dclose(dset);
  H5Sclose(space);
}

TEST(MotionDataset, RoundTripKeepsEveryField) {
  TempDir dir;
  const std::string path = dir.Path("motions.h5");
  const MotionDataset written = MakeDataset();
  WriteDataset(path, written);
  const MotionDataset read = ReadDataset(path);
  EXPECT_EQ(read.format_version, MotionDataset::kFormatVersion);
  EXPECT_EQ(read.robot, written.robot);
  EXPECT_EQ(read.joint_names, written.joint_names);
  ASSERT_EQ(read.clips.size(), written.clips.size());
  for (size_t i = 0; i < written.clips.size(); ++i) ExpectClipEq(read.clips[i], written.clips[i]);
  // The order is the written one, not HDF5's alphabetical listing (a_jump, b_run, walk_01).
  EXPECT_EQ(read.clips[0].name, "walk_01");
  EXPECT_EQ(read.clips[2].name, "a_jump");
  EXPECT_TRUE(read.clips[1].tags.empty());
  EXPECT_EQ(FilesIn(dir.path()), std::vector<std::string>{"motions.h5"});  // no temp file left behind
}

TEST(MotionDataset, DatasetWithoutClipsRoundTrips) {
  TempDir dir;
  const std::string path = dir.Path("empty.h5");
  MotionDataset written = MakeDataset();
  written.clips.clear();
  WriteDataset(path, written);
  const MotionDataset read = ReadDataset(path);
  EXPECT_EQ(read.robot, "g1");
  EXPECT_EQ(read.joint_names, written.joint_names);
  EXPECT_TRUE(read.clips.empty());
}

TEST(MotionDataset, SameDatasetGivesIdenticalBytes) {
  // No timestamps in the file, so a dataset's hash identifies its content.
  TempDir dir;
  WriteDataset(dir.Path("a.h5"), MakeDataset());
  // HDF5 timestamps have one-second resolution: make sure the second write is in a later second.
  const std::time_t first = std::time(nullptr);
  while (std::time(nullptr) == first) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  WriteDataset(dir.Path("b.h5"), MakeDataset());
  const std::string a = ReadBytes(dir.Path("a.h5"));
  EXPECT_FALSE(a.empty());
  EXPECT_TRUE(a == ReadBytes(dir.Path("b.h5")));
}

TEST(MotionDataset, FailedWriteLeavesNoFile) {
  TempDir dir;
  const std::string path = dir.Path("bad.h5");
  MotionDataset d = MakeDataset();
  d.clips[1].joint_pos.pop_back();  // no longer (N, J)
  const std::string msg = ErrorOf([&] { WriteDataset(path, d); });
  EXPECT_CONTAINS(msg, path);
  EXPECT_CONTAINS(msg, "clip 'b_run'");
  EXPECT_CONTAINS(msg, "joint_pos");
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(TempPathFor(path)));
  EXPECT_TRUE(FilesIn(dir.path()).empty());
}

TEST(MotionDataset, FailedWriteKeepsTheExistingFile) {
  TempDir dir;
  const std::string path = dir.Path("motions.h5");
  WriteDataset(path, MakeDataset());
  const std::string before = ReadBytes(path);
  MotionDataset d = MakeDataset();
  d.clips[0].fps = 0;
  EXPECT_CONTAINS(ErrorOf([&] { WriteDataset(path, d); }), "fps must be > 0");
  EXPECT_TRUE(ReadBytes(path) == before);
  EXPECT_EQ(FilesIn(dir.path()), std::vector<std::string>{"motions.h5"});
}

TEST(MotionDataset, FailureAfterTheFileIsWrittenRemovesTheTempFile) {
  // A directory in the way makes the final rename fail after the HDF5 file was completely written.
  TempDir dir;
  const std::string path = dir.Path("taken");
  fs::create_directory(path);
  EXPECT_CONTAINS(ErrorOf([&] { WriteDataset(path, MakeDataset()); }), path);
  EXPECT_FALSE(fs::exists(TempPathFor(path)));
  EXPECT_EQ(FilesIn(dir.path()), std::vector<std::string>{"taken"});
  EXPECT_TRUE(fs::is_directory(path));
}

TEST(MotionDataset, WriteRejectsBadOrDuplicateClipNames) {
  TempDir dir;
  const std::string path = dir.Path("names.h5");
  MotionDataset d = MakeDataset();
  d.clips[1].name = "walk_01";
  EXPECT_CONTAINS(ErrorOf([&] { WriteDataset(path, d); }), "clip 'walk_01' appears twice");
  d = MakeDataset();
  d.clips[1].name = "";
  EXPECT_CONTAINS(ErrorOf([&] { WriteDataset(path, d); }), "empty name");
  d = MakeDataset();
  d.clips[1].name = "walks/01";
  EXPECT_CONTAINS(ErrorOf([&] { WriteDataset(path, d); }), "clip 'walks/01': the name contains '/'");
  EXPECT_TRUE(FilesIn(dir.path()).empty());
}

TEST(MotionDataset, MissingFile) {
  TempDir dir;
  const std::string path = dir.Path("absent.h5");
  EXPECT_EQ(ErrorOf([&] { ReadDataset(path); }), path + ": file not found");
}

TEST(MotionDataset, TextFileIsNotHdf5) {
  TempDir dir;
  const std::string path = dir.Path("notes.h5");
  WriteFile(path, "frame,x,y,z\n0,0.1,0.2,0.3\n");
  EXPECT_EQ(ErrorOf([&] { ReadDataset(path); }), path + ": not an HDF5 file (or truncated)");
}

TEST(MotionDataset, TruncatedFile) {
  TempDir dir;
  const std::string full = dir.Path("full.h5");
  WriteDataset(full, MakeDataset());
  const std::string bytes = ReadBytes(full);
  ASSERT_GT(bytes.size(), 1000u);
  const std::string half = dir.Path("half.h5");
  WriteFile(half, bytes.substr(0, bytes.size() / 2));
  const std::string msg = ErrorOf([&] { ReadDataset(half); });
  EXPECT_EQ(msg.rfind(half + ": truncated or damaged: ", 0), 0u) << msg;
}

// The checksum in the user block catches one changed byte anywhere after it, before libhdf5 parses the file
// (a damaged global heap makes libhdf5 1.10 loop forever: tests/fuzz/known_third_party).
TEST(MotionDataset, AFlippedByteAnywhereIsRefusedAsDamaged) {
  TempDir dir;
  const std::string full = dir.Path("full.h5");
  WriteDataset(full, MakeDataset());
  const std::string bytes = ReadBytes(full);
  EXPECT_EQ(bytes.rfind("mimicpool-motion fnv1a64 ", 0), 0u);
  for (size_t at : {size_t{512}, bytes.size() / 3, bytes.size() / 2, bytes.size() - 1}) {
    std::string bad = bytes;
    bad[at] = static_cast<char>(bad[at] ^ 0x10);
    const std::string path = dir.Path("flipped.h5");
    WriteFile(path, bad);
    const std::string msg = ErrorOf([&] { ReadDataset(path); });
    EXPECT_EQ(msg.rfind(path + ": damaged (checksum ", 0), 0u) << "byte " << at << ": " << msg;
  }
  std::string bad_header = bytes;
  bad_header[30] = 'z';  // inside the hexadecimal checksum
  WriteFile(dir.Path("header.h5"), bad_header);
  EXPECT_NE(ErrorOf([&] { ReadDataset(dir.Path("header.h5")); }), "");
  // A damaged tag does not make the file an unchecked one (found by fuzzing: libhdf5 then overran memory).
  std::string bad_tag = bytes;
  bad_tag[14] = '\x97';
  WriteFile(dir.Path("tag.h5"), bad_tag);
  EXPECT_EQ(ErrorOf([&] { ReadDataset(dir.Path("tag.h5")); }),
            dir.Path("tag.h5") + ": damaged: its checksum header is unreadable");
}

// Files without the checksum (h5py's, or mimicpool's before it) are still read: the user block is optional.
TEST(MotionDataset, AFileWithoutTheChecksumBlockIsStillRead) {
  TempDir dir;
  const std::string full = dir.Path("full.h5");
  WriteDataset(full, MakeDataset());
  std::string bytes = ReadBytes(full);
  std::fill(bytes.begin(), bytes.begin() + 512, '\0');  // HDF5 ignores its user block; no tag now
  const std::string path = dir.Path("plain.h5");
  WriteFile(path, bytes);
  EXPECT_EQ(ReadDataset(path).clips.size(), MakeDataset().clips.size());
}

TEST(MotionDataset, FileWithoutFormatAttribute) {
  TempDir dir;
  const std::string path = dir.Path("other.h5");
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  ASSERT_GE(H5Fclose(file), 0);
  EXPECT_EQ(ErrorOf([&] { ReadDataset(path); }),
            path + ": not a mimicpool motion dataset (no 'format' attribute)");
}

TEST(MotionDataset, UnsupportedFormatVersion) {
  TempDir dir;
  const std::string path = dir.Path("future.h5");
  WriteDataset(path, MakeDataset());
  EditFile(path, [](hid_t file) {
    const hid_t attr = H5Aopen_by_name(file, "/", "format_version", H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(attr, 0);
    const int version = MotionDataset::kFormatVersion + 1;
    EXPECT_GE(H5Awrite(attr, H5T_NATIVE_INT, &version), 0);
    H5Aclose(attr);
  });
  EXPECT_CONTAINS(ErrorOf([&] { ReadDataset(path); }),
                  path + ": unsupported format_version " + std::to_string(MotionDataset::kFormatVersion + 1));
}

TEST(MotionDataset, ClipWithoutJointPos) {
  TempDir dir;
  const std::string path = dir.Path("nojoints.h5");
  WriteDataset(path, MakeDataset());
  EditFile(path, [](hid_t file) { EXPECT_GE(H5Ldelete(file, "/clips/walk_01/joint_pos", H5P_DEFAULT), 0); });
  const std::string msg = ErrorOf([&] { ReadDataset(path); });
  EXPECT_EQ(msg.rfind(path + ": clip 'walk_01': joint_pos: missing", 0), 0u) << msg;
}

TEST(MotionDataset, WrongJointColumnCount) {
  TempDir dir;
  const std::string path = dir.Path("cols.h5");
  WriteDataset(path, MakeDataset());
  EditFile(path, [](hid_t file) { ReplaceMatrix(file, "/clips/walk_01/joint_pos", 5, kJoints + 1); });
  EXPECT_EQ(ErrorOf([&] { ReadDataset(path); }),
            path + ": clip 'walk_01': joint_pos: expected 29 columns (one per joint), got 30");
}

TEST(MotionDataset, RowCountsMustAgree) {
  TempDir dir;
  const std::string path = dir.Path("rows.h5");
  WriteDataset(path, MakeDataset());
  EditFile(path, [](hid_t file) { ReplaceMatrix(file, "/clips/b_run/root_quat", 4, 4); });
  EXPECT_EQ(ErrorOf([&] { ReadDataset(path); }),
            path + ": clip 'b_run': root_quat: expected 3 rows (as root_pos), got 4");
}

TEST(MotionDataset, QuaternionConventionIsChecked) {
  TempDir dir;
  const std::string path = dir.Path("xyzw.h5");
  WriteDataset(path, MakeDataset());
  // The rewritten dataset carries no convention attribute: missing is an error too.
  EditFile(path, [](hid_t file) { ReplaceMatrix(file, "/clips/a_jump/root_quat", 2, 4); });
  EXPECT_CONTAINS(ErrorOf([&] { ReadDataset(path); }), "clip 'a_jump': root_quat: convention: missing attribute");
  EditFile(path, [](hid_t file) {
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, 4);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t attr =
        H5Acreate_by_name(file, "/clips/a_jump/root_quat", "convention", type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(attr, 0);
    EXPECT_GE(H5Awrite(attr, type, "xyzw"), 0);  // fixed-length, as numpy bytes would be written
    H5Aclose(attr);
    H5Sclose(space);
    H5Tclose(type);
  });
  EXPECT_CONTAINS(ErrorOf([&] { ReadDataset(path); }), "clip 'a_jump': root_quat: convention is 'xyzw'");
}

TEST(MotionDataset, ClipNotListedInClipOrder) {
  TempDir dir;
  const std::string path = dir.Path("extra.h5");
  WriteDataset(path, MakeDataset());
  EditFile(path, [](hid_t file) {
    const hid_t group = H5Gcreate2(file, "/clips/stray", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(group, 0);
    H5Gclose(group);
  });
  EXPECT_EQ(ErrorOf([&] { ReadDataset(path); }), path + ": clip_order lists 3 clips but /clips has 4 entries");
}

// Objects still open in any file (files, groups, datasets, attributes, committed types). A handle leaked
// on any path keeps its file open and shows up here. (Transient dataspaces, types and property lists
// cannot be counted through the public API; the same RAII wrapper closes them.)
ssize_t OpenObjects() { return H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL); }

TEST(MotionDataset, ClosesEveryHandleOnSuccessAndOnError) {
  TempDir dir;
  const std::string good = dir.Path("good.h5");
  WriteDataset(good, MakeDataset());
  std::vector<std::string> bad_files;
  const auto make_bad = [&](const std::string& name, const std::function<void(hid_t)>& edit) {
    bad_files.push_back(dir.Path(name));
    WriteDataset(bad_files.back(), MakeDataset());
    EditFile(bad_files.back(), edit);
  };
  make_bad("cols.h5", [](hid_t file) { ReplaceMatrix(file, "/clips/b_run/joint_pos", 3, 2); });
  make_bad("rows.h5", [](hid_t file) { ReplaceMatrix(file, "/clips/a_jump/root_pos", 3, 3); });
  make_bad("noconv.h5", [](hid_t file) { ReplaceMatrix(file, "/clips/a_jump/root_quat", 2, 4); });
  make_bad("nofps.h5", [](hid_t file) { EXPECT_GE(H5Adelete_by_name(file, "/clips/b_run", "fps", H5P_DEFAULT), 0); });
  make_bad("noorder.h5", [](hid_t file) { EXPECT_GE(H5Ldelete(file, "/clip_order", H5P_DEFAULT), 0); });
  bad_files.push_back(dir.Path("text.h5"));
  WriteFile(bad_files.back(), "not hdf5");
  fs::create_directory(dir.Path("taken"));
  ASSERT_EQ(OpenObjects(), 0);

  WriteDataset(dir.Path("out.h5"), MakeDataset());
  EXPECT_EQ(OpenObjects(), 0) << "after a write";
  ReadDataset(good);
  EXPECT_EQ(OpenObjects(), 0) << "after a read";
  for (const std::string& bad : bad_files) {
    const std::string msg = ErrorOf([&] { ReadDataset(bad); });
    EXPECT_EQ(msg.rfind(bad + ": ", 0), 0u) << msg;
    EXPECT_EQ(OpenObjects(), 0) << "after: " << msg;
  }
  ErrorOf([&] { WriteDataset(dir.Path("taken"), MakeDataset()); });  // fails late: rename onto a directory
  EXPECT_EQ(OpenObjects(), 0) << "after a failed write";
}

TEST(MotionDataset, H5dumpShowsTheDocumentedNames) {
  std::string out;
  if (RunCommand("command -v h5dump", &out) != 0) GTEST_SKIP() << "h5dump is not installed (Debian: hdf5-tools)";
  TempDir dir;
  const std::string path = dir.Path("motions.h5");
  WriteDataset(path, MakeDataset());
  ASSERT_EQ(RunCommand("h5dump -H '" + path + "'", &out), 0) << out;
  for (const char* name : {"\"format\"", "\"format_version\"", "\"robot\"", "\"joint_names\"", "\"clip_order\"",
                           "GROUP \"clips\"", "GROUP \"walk_01\"", "\"root_pos\"", "\"root_quat\"", "\"convention\"",
                           "\"joint_pos\"", "\"fps\"", "\"source\"", "\"weight\"", "\"tags\"", "\"split\"",
                           "\"label\"", "H5T_IEEE_F64LE", "( 5, 29 )"})
    EXPECT_CONTAINS(out, name);
}

// The first of python3 on PATH or the system one that has h5py (a pyenv python3 may shadow it).
std::string PythonWithH5py() {
  for (const char* python : {"python3", "/usr/bin/python3"}) {
    std::string out;
    if (RunCommand(std::string(python) + " -c 'import h5py'", &out) == 0) return python;
  }
  return "";
}

TEST(MotionDataset, H5pyReadsTheFile) {
  const std::string python = PythonWithH5py();
  if (python.empty()) GTEST_SKIP() << "no python3 with h5py (Debian: python3-h5py)";
  TempDir dir;
  const std::string path = dir.Path("motions.h5");
  WriteDataset(path, MakeDataset());
  const std::string script =
      "import sys, h5py\n"
      "f = h5py.File(sys.argv[1], 'r')\n"
      "c = f['clips/walk_01']\n"
      "print(c['joint_pos'].shape, f.attrs['robot'], f.attrs['joint_names'][28], c.attrs['fps'],\n"
      "      list(c.attrs['tags']), len(f['clips/b_run'].attrs['tags']), c['root_quat'].attrs['convention'],\n"
      "      list(f['clip_order'].asstr()[()]), sep='|')\n";
  std::string out;
  ASSERT_EQ(RunCommand(python + " -c \"" + script + "\" '" + path + "'", &out), 0) << out;
  EXPECT_EQ(out, "(5, 29)|g1|joint_28|30.0|['walk', 'flat']|0|wxyz|['walk_01', 'b_run', 'a_jump']\n");
}

}  // namespace
}  // namespace mimicpool
