// Motion datasets as HDF5 files, through the HDF5 C API. The schema is documented in
// docs/motion_format.md; keep the two in step.
#include "motion_data/motion_dataset.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "motion_data/dataset_checksum.h"
#include "motion_data/h5_io.h"

namespace mimicpool {
namespace {

using namespace h5;  // NOLINT: this file is written in terms of the HDF5 helpers

constexpr const char* kFormatName = "mimicpool-motion";
constexpr const char* kQuatConvention = "wxyz";
constexpr hsize_t kUserBlock = kDatasetUserBlock;  // holds the checksum line (dataset_checksum.h)

// Clip names are HDF5 link names under /clips: a '/' would create nested groups, "." is the group itself.
void CheckClipName(const std::string& name, const std::string& where) {
  if (name.empty()) throw Error(where + "a clip has an empty name (clip names are HDF5 group names)");
  if (name.find('/') != std::string::npos)
    throw Error(where + "clip '" + name + "': the name contains '/' (clip names are HDF5 group names)");
  if (name == ".") throw Error(where + "clip '.': not a valid clip name (clip names are HDF5 group names)");
}

void WriteClip(hid_t clips, const MotionClip& clip, hsize_t num_joints, const std::string& path) {
  const std::string where = path + ": clip '" + clip.name + "': ";
  Handle lcpl(CheckId(H5Pcreate(H5P_LINK_CREATE), where + "cannot create a property list"), H5Pclose);
  CheckOk(H5Pset_char_encoding(lcpl.get(), H5T_CSET_UTF8), where + "cannot set the name encoding");
  Handle gcpl = CreationProperties(H5P_GROUP_CREATE, where);
  Handle group(CheckId(H5Gcreate2(clips, clip.name.c_str(), lcpl.get(), gcpl.get(), H5P_DEFAULT),
                       where + "cannot create the group"),
               H5Gclose);
  WriteMatrix(group.get(), "root_pos", clip.root_pos, 3, where);
  {
    Handle quat = WriteMatrix(group.get(), "root_quat", clip.root_quat, 4, where);
    WriteStringAttribute(quat.get(), "convention", kQuatConvention, where + "root_quat: ");
  }
  WriteMatrix(group.get(), "joint_pos", clip.joint_pos, num_joints, where);
  WriteDoubleAttribute(group.get(), "fps", clip.fps, where);
  WriteStringAttribute(group.get(), "source", clip.source, where);
  WriteDoubleAttribute(group.get(), "weight", clip.weight, where);
  WriteStringListAttribute(group.get(), "tags", clip.tags, where);
  WriteStringAttribute(group.get(), "split", clip.split, where);
  WriteStringAttribute(group.get(), "label", clip.label, where);
  // Only retargeted clips carry it, so files of other clips stay as they were.
  if (!clip.retarget.empty()) WriteStringAttribute(group.get(), "retarget", clip.retarget, where);
}

void WriteContents(hid_t file, const MotionDataset& dataset, const std::string& path) {
  const std::string where = path + ": ";
  Handle root(CheckId(H5Gopen2(file, "/", H5P_DEFAULT), where + "cannot open the root group"), H5Gclose);
  WriteStringAttribute(root.get(), "format", kFormatName, where);
  WriteInt32Attribute(root.get(), "format_version", MotionDataset::kFormatVersion, where);
  WriteStringAttribute(root.get(), "robot", dataset.robot, where);
  WriteStringListAttribute(root.get(), "joint_names", dataset.joint_names, where);

  std::vector<std::string> order;
  for (const MotionClip& clip : dataset.clips) order.push_back(clip.name);
  WriteStringListDataset(root.get(), "clip_order", order, where);

  Handle gcpl = CreationProperties(H5P_GROUP_CREATE, where + "clips");
  Handle clips(CheckId(H5Gcreate2(root.get(), "clips", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT),
                       where + "clips: cannot create the group"),
               H5Gclose);
  for (const MotionClip& clip : dataset.clips) WriteClip(clips.get(), clip, dataset.joint_names.size(), path);
}

// ---------------------------------------------------------------------------------------------------
// Reading.

MotionClip ReadClip(hid_t clips, const std::string& name, hsize_t num_joints, const std::string& path) {
  const std::string where = path + ": clip '" + name + "': ";
  const htri_t exists = H5Lexists(clips, name.c_str(), H5P_DEFAULT);
  if (exists < 0) Fail(where + "cannot look up the group");
  if (!exists) throw Error(where + "listed in clip_order but there is no group /clips/" + name);
  Handle group(CheckId(H5Gopen2(clips, name.c_str(), H5P_DEFAULT), where + "not a group"), H5Gclose);

  MotionClip clip;
  clip.name = name;
  hsize_t frames = 0;
  {
    Handle dset = OpenMatrix(group.get(), "root_pos", 3, "x, y, z", where, &frames);
    clip.root_pos = ReadMatrix(dset.get(), frames, 3, where + "root_pos");
  }
  {
    hsize_t rows = 0;
    Handle dset = OpenMatrix(group.get(), "root_quat", 4, "w, x, y, z", where, &rows);
    if (rows != frames)
      throw Error(where + "root_quat: expected " + std::to_string(frames) + " rows (as root_pos), got " +
                  std::to_string(rows));
    // The attribute is required: a quaternion stored x-first would otherwise load as a wrong rotation.
    Handle conv = RequireAttribute(dset.get(), "convention", where + "root_quat: ");
    const std::string convention = ReadOneString(conv.get(), where + "root_quat: convention");
    if (convention != kQuatConvention)
      throw Error(where + "root_quat: convention is '" + convention + "', only '" + kQuatConvention +
                  "' (w first) is supported");
    clip.root_quat = ReadMatrix(dset.get(), rows, 4, where + "root_quat");
  }
  {
    hsize_t rows = 0;
    Handle dset = OpenMatrix(group.get(), "joint_pos", num_joints, "one per joint", where, &rows);
    if (rows != frames)
      throw Error(where + "joint_pos: expected " + std::to_string(frames) + " rows (as root_pos), got " +
                  std::to_string(rows));
    clip.joint_pos = ReadMatrix(dset.get(), rows, num_joints, where + "joint_pos");
  }

  clip.fps = ReadDoubleAttribute(RequireAttribute(group.get(), "fps", where).get(), where + "fps");
  clip.source = ReadStringAttribute(group.get(), "source", "", where);
  {
    Handle weight = OpenAttribute(group.get(), "weight", where + "weight");
    if (weight.valid()) clip.weight = ReadDoubleAttribute(weight.get(), where + "weight");
  }
  {
    Handle tags = OpenAttribute(group.get(), "tags", where + "tags");
    if (tags.valid()) clip.tags = ReadStrings({tags.get(), true}, where + "tags");
  }
  clip.split = ReadStringAttribute(group.get(), "split", clip.split, where);
  clip.label = ReadStringAttribute(group.get(), "label", "", where);
  clip.retarget = ReadStringAttribute(group.get(), "retarget", "", where);
  ValidateClipShape(clip, static_cast<int>(num_joints), path);
  return clip;
}

// Reads the header into `dataset`, hands it to `on_header`, then each clip to `on_clip` as it is read.
void ReadContents(hid_t file, const std::string& path, MotionDataset& dataset, const DatasetHeaderFn& on_header,
                  const DatasetClipFn& on_clip) {
  const std::string where = path + ": ";
  Handle root(CheckId(H5Gopen2(file, "/", H5P_DEFAULT), where + "cannot open the root group"), H5Gclose);
  {
    Handle format = OpenAttribute(root.get(), "format", where + "format");
    if (!format.valid()) throw Error(where + "not a mimicpool motion dataset (no 'format' attribute)");
    const std::string name = ReadOneString(format.get(), where + "format");
    if (name != kFormatName)
      throw Error(where + "not a mimicpool motion dataset (format is '" + name + "', expected '" + kFormatName + "')");
  }
  dataset.format_version =
      ReadIntAttribute(RequireAttribute(root.get(), "format_version", where).get(), where + "format_version");
  if (dataset.format_version != MotionDataset::kFormatVersion)
    throw Error(where + "unsupported format_version " + std::to_string(dataset.format_version) +
                " (this build reads version " + std::to_string(MotionDataset::kFormatVersion) + ")");
  dataset.robot = ReadOneString(RequireAttribute(root.get(), "robot", where).get(), where + "robot");
  dataset.joint_names =
      ReadStrings({RequireAttribute(root.get(), "joint_names", where).get(), true}, where + "joint_names");

  std::vector<std::string> order;
  {
    const htri_t exists = H5Lexists(root.get(), "clip_order", H5P_DEFAULT);
    if (exists < 0) Fail(where + "clip_order: cannot look up the dataset");
    if (!exists) throw Error(where + "clip_order: missing dataset");
    Handle dset(CheckId(H5Dopen2(root.get(), "clip_order", H5P_DEFAULT), where + "clip_order: not a dataset"),
                H5Dclose);
    order = ReadStrings({dset.get(), false}, where + "clip_order");
  }
  std::set<std::string> seen;
  for (const std::string& name : order) {
    CheckClipName(name, where + "clip_order: ");
    if (!seen.insert(name).second) throw Error(where + "clip_order: clip '" + name + "' is listed twice");
  }

  const htri_t exists = H5Lexists(root.get(), "clips", H5P_DEFAULT);
  if (exists < 0) Fail(where + "clips: cannot look up the group");
  if (!exists) throw Error(where + "clips: missing group");
  Handle clips(CheckId(H5Gopen2(root.get(), "clips", H5P_DEFAULT), where + "clips: not a group"), H5Gclose);
  H5G_info_t info;
  CheckOk(H5Gget_info(clips.get(), &info), where + "clips: cannot list the group");
  // Every clip must be listed, or one added by another tool would be dropped without a word.
  if (info.nlinks != order.size())
    throw Error(where + "clip_order lists " + std::to_string(order.size()) + " clips but /clips has " +
                std::to_string(info.nlinks) + " entries");
  on_header(dataset, order.size());
  for (const std::string& name : order) on_clip(ReadClip(clips.get(), name, dataset.joint_names.size(), path));
}

}  // namespace

void WriteDataset(const std::string& path, const MotionDataset& dataset) {
  // Everything that can be checked is checked before a file is created.
  std::set<std::string> names;
  for (const MotionClip& clip : dataset.clips) {
    CheckClipName(clip.name, path + ": ");
    if (!names.insert(clip.name).second)
      throw Error(path + ": clip '" + clip.name + "' appears twice (clip names must be unique)");
    ValidateClipShape(clip, static_cast<int>(dataset.joint_names.size()), path);
  }
  WriteAtomically(path, [&](const std::string& tmp) {
    SilenceHdf5Errors silence;
    Handle fcpl(CheckId(H5Pcreate(H5P_FILE_CREATE), path + ": cannot create a property list"), H5Pclose);
    CheckOk(H5Pset_userblock(fcpl.get(), kUserBlock), path + ": cannot reserve the user block");
    Handle file(
        CheckId(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl.get(), H5P_DEFAULT), path + ": cannot create " + tmp),
        H5Fclose);
    WriteContents(file.get(), dataset, path);  // closes every object it opened before returning
    CheckOk(file.Close(), path + ": cannot finish writing the file (disk full?)");
    WriteDatasetChecksum(tmp, path);
  });
}

void ReadDatasetClips(const std::string& path, const DatasetHeaderFn& on_header, const DatasetClipFn& on_clip) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec) && !ec) throw Error(path + ": file not found");
  VerifyDatasetChecksum(path);
  SilenceHdf5Errors silence;
  // H5Fis_hdf5 looks for the signature; H5Fopen then also rejects a file shorter than its recorded end.
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    throw Error(path + ": not an HDF5 file (or truncated)");
  }
  Handle file(CheckId(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), path + ": not an HDF5 file (or truncated)"),
              H5Fclose);
  MotionDataset header;
  ReadContents(file.get(), path, header, on_header, on_clip);
  CheckOk(file.Close(), path + ": cannot close the file");
}

MotionDataset ReadDataset(const std::string& path) {
  MotionDataset dataset;
  ReadDatasetClips(
      path, [&](const MotionDataset& header, size_t) { dataset = header; },
      [&](MotionClip&& clip) { dataset.clips.push_back(std::move(clip)); });
  return dataset;
}

}  // namespace mimicpool
