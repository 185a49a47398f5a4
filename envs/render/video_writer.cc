#include "envs/render/video_writer.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <vector>

#include "envs/common/error.h"
#include "envs/common/files.h"

extern char** environ;

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

}  // namespace

VideoWriter::VideoWriter(const std::string& path, const VideoOptions& options) : path_(path), options_(options) {
  if (options.width <= 0 || options.height <= 0 || options.width % 2 || options.height % 2)
    throw Error(path + ": video size must be positive and even (H.264 in yuv420p), got " +
                std::to_string(options.width) + "x" + std::to_string(options.height));
  if (!(options.fps > 0)) throw Error(path + ": video frame rate must be positive, got " + std::to_string(options.fps));
  const fs::path parent = fs::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty() && !fs::is_directory(parent)) {
    fs::create_directories(parent, ec);
    if (ec || !fs::is_directory(parent))
      throw Error(path + ": cannot create directory " + parent.string() + (ec ? ": " + ec.message() : ""));
  }
  tmp_ = TempPathFor(path);
  log_ = tmp_ + ".log";
  // The output is named .tmp.<pid>, so the container is given (-f mp4) rather than guessed from the name.
  const std::string size = std::to_string(options.width) + "x" + std::to_string(options.height);
  const std::vector<std::string> args = {options.program,
                                         "-y",
                                         "-loglevel",
                                         "error",
                                         "-f",
                                         "rawvideo",
                                         "-pix_fmt",
                                         "rgb24",
                                         "-s",
                                         size,
                                         "-r",
                                         std::to_string(options.fps),
                                         "-i",
                                         "-",
                                         "-c:v",
                                         "libx264",
                                         "-pix_fmt",
                                         "yuv420p",
                                         "-crf",
                                         std::to_string(options.crf),
                                         "-f",
                                         "mp4",
                                         tmp_};
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) throw Error(path + ": cannot make a pipe for the encoder: " + std::strerror(errno));
  // The child reads frames on stdin and writes its messages to the log (shown if it fails).
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, fds[0], 0);
  posix_spawn_file_actions_addopen(&fa, 2, log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 2, 1);
  const int rc = posix_spawnp(&pid_, options.program.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  close(fds[0]);
  if (rc != 0) {
    close(fds[1]);
    pid_ = -1;
    RemoveTemporaries();
    throw Error(path + ": cannot run the video encoder '" + options.program + "' (" + std::strerror(rc) +
                "); install ffmpeg (Debian package ffmpeg, scripts/install_deps.sh)");
  }
  fd_ = fds[1];
  // A dead encoder must surface as an error from Write, not kill this process with SIGPIPE.
  struct sigaction ignore {};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  sigaction(SIGPIPE, &ignore, &old_sigpipe_);
}

VideoWriter::~VideoWriter() {
  if (pid_ < 0) return;
  if (fd_ >= 0) close(fd_);
  kill(pid_, SIGTERM);
  Reap();
  RemoveTemporaries();
  sigaction(SIGPIPE, &old_sigpipe_, nullptr);
}

void VideoWriter::Write(const Image& frame) {
  if (fd_ < 0) throw Error(path_ + ": video already closed");
  if (frame.width != options_.width || frame.height != options_.height)
    throw Error(path_ + ": frame is " + std::to_string(frame.width) + "x" + std::to_string(frame.height) +
                ", the video " + std::to_string(options_.width) + "x" + std::to_string(options_.height));
  const double t0 = Now();
  const uint8_t* p = frame.rgb.data();
  size_t left = frame.rgb.size();
  while (left > 0) {
    const ssize_t n = write(fd_, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = std::strerror(errno);
      close(fd_);
      fd_ = -1;
      const int status = Reap();
      const std::string log = EncoderLog();
      RemoveTemporaries();
      sigaction(SIGPIPE, &old_sigpipe_, nullptr);
      throw Error(path_ + ": the video encoder stopped after " + std::to_string(frames_) + " frames (" + why +
                  (WIFEXITED(status) ? ", exit status " + std::to_string(WEXITSTATUS(status)) : "") + ")" +
                  (log.empty() ? "" : ": " + log));
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
  wait_s_ += Now() - t0;
  ++frames_;
}

void VideoWriter::Close() {
  if (pid_ < 0) throw Error(path_ + ": video already closed");
  const double t0 = Now();
  close(fd_);
  fd_ = -1;
  const int status = Reap();
  wait_s_ += Now() - t0;
  sigaction(SIGPIPE, &old_sigpipe_, nullptr);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    const std::string log = EncoderLog();
    RemoveTemporaries();
    throw Error(path_ + ": the video encoder '" + options_.program + "' failed (" +
                (WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                                   : "signal " + std::to_string(WTERMSIG(status))) +
                ")" + (log.empty() ? "" : ": " + log));
  }
  std::error_code ec;
  fs::remove(log_, ec);
  fs::rename(tmp_, path_, ec);
  if (ec) {
    fs::remove(tmp_, ec);
    throw Error(path_ + ": cannot move the finished video into place: " + ec.message());
  }
}

int VideoWriter::Reap() {
  int status = 0;
  struct rusage usage {};
  while (wait4(pid_, &status, 0, &usage) < 0 && errno == EINTR) {
  }
  pid_ = -1;
  encoder_cpu_s_ =
      usage.ru_utime.tv_sec + 1e-6 * usage.ru_utime.tv_usec + usage.ru_stime.tv_sec + 1e-6 * usage.ru_stime.tv_usec;
  return status;
}

std::string VideoWriter::EncoderLog() const {
  std::string text;
  try {
    text = ReadText(log_);
  } catch (const Error&) {
    return "";
  }
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  if (text.size() > 600) text = "..." + text.substr(text.size() - 600);
  return text;
}

void VideoWriter::RemoveTemporaries() const {
  std::error_code ec;
  fs::remove(tmp_, ec);
  fs::remove(log_, ec);
}

}  // namespace mimicpool
