#include "motion_data/library_store.h"

#include <fcntl.h>
#include <malloc.h>
#include <sys/file.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <utility>

#include "envs/common/checksum.h"
#include "envs/common/error.h"
#include "envs/common/progress.h"
#include "motion_data/dataset_checksum.h"
#include "motion_data/motion_dataset.h"

namespace mimicpool {
namespace {

constexpr char kMagic[9] = "MPLIB01\n";  // 8 bytes; bump the digits when the record layout changes
constexpr const char* kPrefix = "mimicpool-library-";
constexpr size_t kHeaderBytes = 32;   // magic, key, clip count, file size
constexpr size_t kProgressClips = 1000;  // fewer clips derive in a moment: no progress lines
// Deriving a clip allocates and frees some 200 KB that glibc keeps (not reused: 4 GB over 23,000 clips, measured);
// handing free pages back every this many clips bounds it.
constexpr int64_t kTrimEveryClips = 256;

std::string Errno() { return std::strerror(errno); }

bool Selected(const std::vector<std::string>& splits, const std::string& split) {
  return splits.empty() || std::find(splits.begin(), splits.end(), split) != splits.end();
}

// What a dataset file is, cheaply: the checksum line of its user block (mimicpool's files), else its size and time.
std::string DatasetIdentity(const std::string& path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path + ": file not found");
  std::ifstream in(path, std::ios::binary);
  char block[kDatasetUserBlock] = {};
  in.read(block, sizeof block);
  const std::string head(block, static_cast<size_t>(in.gcount()));
  const std::string tag = "mimicpool-motion fnv1a64 ";
  if (head.compare(0, tag.size(), tag) == 0) return head.substr(0, head.find('\n'));
  const auto time = std::filesystem::last_write_time(path, ec).time_since_epoch().count();
  return std::to_string(size) + " " + std::to_string(time);
}

uint64_t LibraryKey(const Robot& robot, const std::vector<std::string>& paths, const KinematicsOptions& k,
                    const std::vector<std::string>& splits) {
  uint64_t h = ChecksumBytes(kMagic, 8);
  const mjModel* m = robot.model();
  h = ChecksumBytes(m->buffer, m->nbuffer, h);  // every array of the model (names too)
  const auto ints = [&h](const std::vector<int>& v) { h = ChecksumBytes(v.data(), v.size() * sizeof(int), h); };
  ints(robot.qpos_adr());
  ints(robot.feet());
  ints(robot.foot_geoms());
  for (const PointRef& p : robot.key_points()) ints({p.is_site ? 1 : 0, p.id});
  ints({robot.root_body(), k.velocity_smoothing});
  h = ChecksumBytes(&k.fps, sizeof k.fps, h);
  for (const std::string& s : splits) h = ChecksumBytes(s.c_str(), s.size() + 1, h);
  for (const std::string& p : paths) {
    const std::string id = DatasetIdentity(p);
    h = ChecksumBytes(id.c_str(), id.size() + 1, h);
  }
  return h;
}

void WriteInfo(const ClipInfo& info, ByteWriter* w) {
  for (const std::string* s : {&info.name, &info.source, &info.split, &info.label, &info.dataset}) w->String(*s);
  w->Put<uint64_t>(info.tags.size());
  for (const std::string& t : info.tags) w->String(t);
  w->Put<double>(info.weight);
}

ClipInfo ReadInfo(ByteReader* in) {
  ClipInfo info;
  for (std::string* s : {&info.name, &info.source, &info.split, &info.label, &info.dataset}) *s = in->String("info");
  const uint64_t tags = in->Get<uint64_t>("tags");
  if (tags > in->left()) throw Error("library file: damaged tag count");
  for (uint64_t t = 0; t < tags; ++t) info.tags.push_back(in->String("tags"));
  info.weight = in->Get<double>("weight");
  return info;
}

// Reads the datasets one clip at a time and hands each selected clip's info and record (info, then the clip
// record; ByteWriter layout) to `sink`.
template <class Sink>
void DeriveClips(const Robot& robot, const std::vector<std::string>& paths, const KinematicsOptions& kinematics,
                 const std::vector<std::string>& splits, Sink&& sink) {
  std::unique_ptr<Progress> progress;
  int64_t done = 0;
  for (size_t di = 0; di < paths.size(); ++di) {
    const std::string& path = paths[di];
    ReadDatasetClips(
        path,
        [&](const MotionDataset& header, size_t num_clips) {
          CheckDatasetRobot(header, robot.config().name, robot.config().joint_names, path);
          if (!progress && num_clips >= kProgressClips)
            progress = std::make_unique<Progress>("derive motion library", static_cast<int64_t>(num_clips), "clips");
        },
        [&](MotionClip&& clip) {
          if (progress) progress->Update(done + 1);
          if (++done % kTrimEveryClips == 0) malloc_trim(0);
          if (!Selected(splits, clip.split)) return;
          ClipInfo info = ClipInfo::Of(clip, path);
          ByteWriter record;
          WriteClipRecord(robot, clip, kinematics, &record);
          sink(std::move(info), std::move(record));
        });
  }
  if (progress) progress->Finish();
  malloc_trim(0);
}


// An open file descriptor holding a shared lock on its file (flock: released when the descriptor closes).
struct LockedFile {
  int fd = -1;
  explicit LockedFile(int f = -1) : fd(f) {}
  LockedFile(const LockedFile&) = delete;
  LockedFile& operator=(const LockedFile&) = delete;
  ~LockedFile() {
    if (fd >= 0) close(fd);
  }
  int release() { return std::exchange(fd, -1); }
};

// A library file mapped read-only. The last holder to let go removes the file (if the name still names it).
class Mapping {
 public:
  Mapping(std::string path, int fd, const char* data, size_t size) : path_(std::move(path)), fd_(fd), data_(data), size_(size) {}
  ~Mapping() {
    munmap(const_cast<char*>(data_), size_);
    struct stat mine, named;
    if (flock(fd_, LOCK_EX | LOCK_NB) == 0 && fstat(fd_, &mine) == 0 && stat(path_.c_str(), &named) == 0 &&
        mine.st_ino == named.st_ino && mine.st_dev == named.st_dev)
      unlink(path_.c_str());
    close(fd_);
  }
  const char* data() const { return data_; }
  size_t size() const { return size_; }

 private:
  std::string path_;
  int fd_;
  const char* data_;
  size_t size_;
};

// Maps `path` read-only, through `fd` if given (open, with a shared lock), else opening it with a shared lock;
// nullptr if there is no such file.
std::shared_ptr<const Mapping> MapFile(const std::string& path, int fd = -1) {
  LockedFile f(fd >= 0 ? fd : open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (f.fd < 0) {
    if (errno == ENOENT) return nullptr;
    throw Error(path + ": cannot open the shared motion library (" + Errno() + ")");
  }
  if (fd < 0 && flock(f.fd, LOCK_SH) != 0)
    throw Error(path + ": cannot lock the shared motion library (" + Errno() + ")");
  struct stat st;
  if (fstat(f.fd, &st) != 0 || st.st_size < static_cast<off_t>(kHeaderBytes))
    throw Error(path + ": the shared motion library is shorter than its header");
  void* p = mmap(nullptr, static_cast<size_t>(st.st_size), PROT_READ, MAP_SHARED, f.fd, 0);
  if (p == MAP_FAILED) throw Error(path + ": cannot map the shared motion library (" + Errno() + ")");
  return std::make_shared<const Mapping>(path, f.release(), static_cast<const char*>(p), static_cast<size_t>(st.st_size));
}

LibraryClips ReadMapping(const std::shared_ptr<const Mapping>& map, const std::string& path, uint64_t key) {
  ByteReader in(map->data(), map->size(), path);
  in.Get<uint64_t>("magic");
  if (std::memcmp(map->data(), kMagic, 8) != 0)
    throw Error(path + ": not a mimicpool motion library file of this version");
  if (in.Get<uint64_t>("key") != key) throw Error(path + ": its key does not match its name");
  const uint64_t clips = in.Get<uint64_t>("clip count");
  if (in.Get<uint64_t>("size") != map->size()) throw Error(path + ": truncated (its size differs from its header's)");
  LibraryClips out;
  for (uint64_t c = 0; c < clips; ++c) {
    out.infos.push_back(ReadInfo(&in));
    const uint64_t record = in.Get<uint64_t>("record size");
    const char* start = in.position();
    out.clips.push_back(ClipKinematics::Read(&in, map));
    if (static_cast<uint64_t>(in.position() - start) != record)
      throw Error(path + ": clip " + std::to_string(c) + ": its record is not the size its header gives");
    out.infos.back().Complete(out.clips.back());
  }
  return out;
}

// Removes library files and locks of the folder that no process holds (left by killed runs, or for other
// datasets).
void RemoveUnheld(const std::string& dir, const std::string& keep) {
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(kPrefix, 0) != 0 || name == keep || name == keep + ".lock") continue;
    // A writer locks its temporary file a moment after creating it: leave young ones alone.
    const auto age = std::filesystem::file_time_type::clock::now() - std::filesystem::last_write_time(entry, ec);
    if (ec || (name.find(".tmp.") != std::string::npos && age < std::chrono::minutes(1))) continue;
    LockedFile f(open(entry.path().c_str(), O_RDONLY | O_CLOEXEC));
    if (f.fd >= 0 && flock(f.fd, LOCK_EX | LOCK_NB) == 0) {
      struct stat mine, named;
      if (fstat(f.fd, &mine) == 0 && stat(entry.path().c_str(), &named) == 0 && mine.st_ino == named.st_ino)
        unlink(entry.path().c_str());
    }
  }
}

// Derives the clips into `path` (through a temporary file, renamed when complete); returns the renamed file's
// descriptor (read-write), holding a shared lock from before the rename so that no sweep removes it.
int WriteLibraryFile(const Robot& robot, const std::vector<std::string>& paths, const KinematicsOptions& kinematics,
                      const std::vector<std::string>& splits, const std::string& path, uint64_t key) {
  const std::string tmp = path + ".tmp." + std::to_string(getpid());
  LockedFile f(open(tmp.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0644));
  if (f.fd < 0) throw Error(tmp + ": cannot create the shared motion library (" + Errno() + ")");
  flock(f.fd, LOCK_SH);
  uint64_t clips = 0, size = kHeaderBytes;
  const auto put = [&](const void* p, size_t n) {
    const char* c = static_cast<const char*>(p);
    while (n > 0) {
      const ssize_t w = write(f.fd, c, n);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) {
        const std::string why = Errno();
        unlink(tmp.c_str());
        throw Error(tmp + ": cannot write the shared motion library (" + why +
                    "; is the folder full? motion.share_dir = \"\" derives in each process instead)");
      }
      c += w;
      n -= static_cast<size_t>(w);
    }
  };
  const uint64_t header[4] = {0, key, 0, 0};
  put(header, sizeof header);
  try {
    DeriveClips(robot, paths, kinematics, splits, [&](ClipInfo&& info, ByteWriter&& record) {
      ByteWriter w;
      WriteInfo(info, &w);
      w.Put<uint64_t>(record.bytes().size());
      put(w.bytes().data(), w.bytes().size());
      put(record.bytes().data(), record.bytes().size());
      size += w.bytes().size() + record.bytes().size();
      ++clips;
    });
  } catch (...) {
    unlink(tmp.c_str());
    throw;
  }
  uint64_t done[4] = {0, key, clips, size};
  std::memcpy(done, kMagic, 8);
  if (pwrite(f.fd, done, sizeof done, 0) != static_cast<ssize_t>(sizeof done) || rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = Errno();
    unlink(tmp.c_str());
    throw Error(path + ": cannot finish the shared motion library (" + why + ")");
  }
  return f.release();
}

LibraryClips LoadShared(const Robot& robot, const std::vector<std::string>& paths, const KinematicsOptions& kinematics,
                        const std::vector<std::string>& splits, const std::string& dir) {
  const uint64_t key = LibraryKey(robot, paths, kinematics, splits);
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(key));
  const std::string name = std::string(kPrefix) + hex + ".bin";
  const std::string path = (std::filesystem::path(dir) / name).string();
  // One process of the machine derives; the others wait here, then map what it wrote.
  LockedFile lock(open((path + ".lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644));
  if (lock.fd < 0)
    throw Error("motion.share_dir '" + dir + "': cannot create files there (" + Errno() +
                "); name a writable folder, or \"\" to derive the library in each process");
  while (flock(lock.fd, LOCK_EX) != 0)
    if (errno != EINTR) throw Error(path + ".lock: cannot lock (" + Errno() + ")");
  // The lock file goes when this process is done with it: a process that still waits on it then finds the
  // library written, and one that makes a new lock file meanwhile at worst derives the same file again.
  struct Unlink {
    std::string path;
    ~Unlink() { unlink(path.c_str()); }
  } unlink_lock{path + ".lock"};
  std::shared_ptr<const Mapping> map = MapFile(path);
  if (map) {
    try {
      return ReadMapping(map, path, key);
    } catch (const Error& e) {  // damaged (a full disk while another version wrote it?): derive it again
      std::fprintf(stderr, "%s; deriving the motion library again\n", e.what());
      unlink(path.c_str());
      map.reset();
    }
  }
  RemoveUnheld(dir, name);
  map = MapFile(path, WriteLibraryFile(robot, paths, kinematics, splits, path, key));
  LibraryClips out = ReadMapping(map, path, key);
  out.derived = true;
  return out;  // the lock is released here; the mapping holds its own shared lock
}

}  // namespace

ClipInfo ClipInfo::Of(const MotionClip& clip, const std::string& dataset) {
  ClipInfo info;
  info.name = clip.name;
  info.source = clip.source;
  info.split = clip.split;
  info.label = clip.label;
  info.tags = clip.tags;
  info.weight = clip.weight;
  info.dataset = dataset;
  return info;
}

void ClipInfo::Complete(const ClipKinematics& k) {
  duration = k.duration();
  num_frames = k.num_frames;
}

std::string ResolveShareDir(const std::string& setting) {
  if (setting != "auto") return setting;
  std::error_code ec;
  return std::filesystem::is_directory("/dev/shm", ec) && access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "";
}

LibraryClips LoadLibraryClips(const Robot& robot, const std::vector<std::string>& paths,
                              const KinematicsOptions& kinematics, const std::vector<std::string>& splits,
                              const std::string& share_dir) {
  if (!share_dir.empty()) return LoadShared(robot, paths, kinematics, splits, share_dir);
  LibraryClips out;
  out.derived = true;
  DeriveClips(robot, paths, kinematics, splits, [&](ClipInfo&& info, ByteWriter&& record) {
    auto owned = std::make_shared<ByteWriter>(std::move(record));
    owned->bytes().shrink_to_fit();
    ByteReader in(owned->bytes().data(), owned->bytes().size(), "clip '" + info.name + "'");
    out.clips.push_back(ClipKinematics::Read(&in, owned));
    info.Complete(out.clips.back());
    out.infos.push_back(std::move(info));
  });
  return out;
}

}  // namespace mimicpool
