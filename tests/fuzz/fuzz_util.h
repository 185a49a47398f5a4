// Shared by the fuzz targets: the oracle (bad input must end in a mimicpool::Error that names its source;
// any other exception, a crash or a sanitizer report is a finding) and a per-process scratch folder for
// readers that take a path.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "envs/common/error.h"

namespace mimicpool::fuzz {

[[noreturn]] inline void Finding(const std::string& what) {
  std::fprintf(stderr, "FUZZ FINDING: %s\n", what.c_str());
  std::abort();
}

inline void Expect(bool ok, const std::string& what) {
  if (!ok) Finding(what);
}

// Runs `parse`; a mimicpool::Error must name `source`, anything else thrown is a finding.
template <class F>
void ExpectCleanError(F&& parse, const std::string& source) {
  try {
    parse();
  } catch (const Error& e) {
    Expect(std::string(e.what()).find(source) != std::string::npos,
           std::string("error does not name its source '") + source + "': " + e.what());
  } catch (const std::exception& e) {
    Finding(std::string("not a mimicpool::Error: ") + e.what());
  }
}

// A scratch folder of this process (tmpfs when there is one), made once.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    const char* base = std::filesystem::exists("/dev/shm") ? "/dev/shm" : "/tmp";
    std::string d = std::string(base) + "/mimicpool_fuzz_" + std::to_string(::getpid());
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline std::string WriteScratch(const std::string& name, const char* data, size_t size) {
  const std::string path = ScratchDir() + "/" + name;
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(data, static_cast<std::streamsize>(size));
  return path;
}

}  // namespace mimicpool::fuzz
