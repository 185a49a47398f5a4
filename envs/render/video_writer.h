// MP4 video from RGB frames, encoded by the `ffmpeg` program (H.264, yuv420p) fed raw frames through a pipe.
//
// Why the program rather than libavcodec: one process boundary instead of linking libav* (no ABI coupling to
// Debian's libavcodec/libavformat versions, whose APIs change between releases), a fraction of the code (no
// muxer, colour conversion or packet loop here), and the encoder runs in its own process, beside the
// renderer, on the second core. The cost is a copy of each frame through the pipe: measured at 960x540, the
// renderer waited 0.9 s on the pipe over 383 frames that took 49 s to render, and ffmpeg used 5 CPU s
// (docs/experiments/notebook.md, "Seeing a rollout"); `mimicpool play` prints these figures for every video.
#pragma once

#include <sys/types.h>

#include <csignal>
#include <string>

#include "envs/render/image_io.h"

namespace mimicpool {

struct VideoOptions {
  int width = 960, height = 540;  // even (yuv420p halves the chroma planes)
  double fps = 50;
  int crf = 20;                    // x264 quality: lower is better and larger
  std::string program = "ffmpeg";  // looked up on PATH
};

class VideoWriter {
 public:
  // Starts the encoder writing `path`.tmp.<pid> (the finished file is renamed into place by Close()). Errors
  // name the path: a directory that cannot be made, the program missing, odd sizes.
  VideoWriter(const std::string& path, const VideoOptions& options);
  // Without Close() (an error on the way): stops the encoder and removes the temporary file.
  ~VideoWriter();
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  // Sends one frame of the configured size; throws (with the encoder's messages) if the encoder has died.
  void Write(const Image& frame);
  // Waits for the encoder, checks its exit status and renames the file into place.
  void Close();

  long frames() const { return frames_; }
  // Seconds this process spent waiting on the encoder (pipe writes and the final wait).
  double wait_seconds() const { return wait_s_; }
  // CPU seconds (user + system) the encoder process used; known after Close().
  double encoder_cpu_seconds() const { return encoder_cpu_s_; }

 private:
  // Waits for the child; returns its wait status and records its CPU time.
  int Reap();
  std::string EncoderLog() const;
  void RemoveTemporaries() const;

  std::string path_, tmp_, log_;
  VideoOptions options_;
  pid_t pid_ = -1;
  int fd_ = -1;
  long frames_ = 0;
  double wait_s_ = 0, encoder_cpu_s_ = 0;
  struct sigaction old_sigpipe_ {};
};

}  // namespace mimicpool
