// Test helpers: the third-party reference files (found through MIMICPOOL_REFERENCE) and temp dirs.
#pragma once

#include <filesystem>
#include <unistd.h>
#include <functional>
#include <string>

#include <gtest/gtest.h>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace mimicpool::testing {

// Skips the calling test (visibly) when MIMICPOOL_REFERENCE is unset; fails it when the variable is set
// but the file is missing. Use as: REQUIRE_REFERENCE(path, "robots/g1_mjlab/g1.xml");
#define REQUIRE_REFERENCE(var, relative)                                                              \
  std::string var;                                                                                    \
  do {                                                                                                \
    const std::string ref_root_ = ::mimicpool::ReferenceDir();                                        \
    if (ref_root_.empty()) GTEST_SKIP() << "MIMICPOOL_REFERENCE is unset: skipping a check against " relative; \
    var = ref_root_ + "/" + (relative);                                                                   \
    ASSERT_TRUE(std::filesystem::exists(var)) << "MIMICPOOL_REFERENCE is set but " << var << " is missing"; \
  } while (0)

// A fresh, empty directory under the system temp dir, removed when the object dies.
class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("mimicpool_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
             std::to_string(counter_++) + "_" + std::to_string(reinterpret_cast<uintptr_t>(this)));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string Path(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  static inline int counter_ = 0;
};

// A fresh, empty directory for a whole test suite (its fixtures share files): temp/mimicpool_<name>_<pid>.
inline std::string FreshSuiteDir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("mimicpool_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

// The message of the mimicpool::Error that `f` throws, "" when it throws none.
inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ::mimicpool::Error& e) {
    return e.what();
  }
  return "";
}

// Writes a text file (test fixtures).
inline void WriteFile(const std::string& path, const std::string& text) {
  FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr) << path;
  std::fwrite(text.data(), 1, text.size(), f);
  std::fclose(f);
}

// Reads a whole text file ("" if it cannot be read).
inline std::string ReadFile(const std::string& path) {
  std::string text;
  if (FILE* f = std::fopen(path.c_str(), "rb")) {
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
    std::fclose(f);
  }
  return text;
}

// The default robot config, resolved against the source tree.
inline std::string DefaultRobotConfig() { return ResolveDataPath("configs/robots/g1.toml"); }

// Runs a shell command, returns its exit status and captures stdout+stderr.
inline int RunCommand(const std::string& cmd, std::string* output) {
  std::string full = cmd + " 2>&1";
  FILE* p = popen(full.c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  output->clear();
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) output->append(buf, n);
  const int status = pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace mimicpool::testing
