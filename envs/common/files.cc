#include "envs/common/files.h"

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "envs/common/error.h"

namespace fs = std::filesystem;

namespace mimicpool {

std::string TempPathFor(const std::string& final_path) {
  return final_path + ".tmp." + std::to_string(::getpid());
}

namespace {

// Removes "<final_path>.tmp.<pid>" files left by processes that no longer run (killed mid-write), so that
// interrupted runs do not accumulate them. A live process's temporary file is left alone.
void RemoveStaleTemporaries(const std::string& final_path) {
  const fs::path p(final_path);
  const fs::path dir = p.parent_path().empty() ? fs::path(".") : p.parent_path();
  const std::string prefix = p.filename().string() + ".tmp.";
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string digits = name.substr(prefix.size());
    if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos || digits.size() > 9) continue;
    const pid_t pid = static_cast<pid_t>(std::stol(digits));
    if (pid == ::getpid() || (::kill(pid, 0) != 0 && errno == ESRCH)) {
      std::error_code rm;
      fs::remove(it->path(), rm);
    }
  }
}

}  // namespace

void WriteAtomically(const std::string& final_path, const std::function<void(const std::string&)>& write) {
  const fs::path parent = fs::path(final_path).parent_path();
  if (!parent.empty() && !fs::exists(parent)) {
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (ec) throw Error(final_path + ": cannot create directory " + parent.string() + ": " + ec.message());
  }
  RemoveStaleTemporaries(final_path);
  const std::string tmp = TempPathFor(final_path);
  try {
    write(tmp);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  fs::rename(tmp, final_path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error(final_path + ": cannot move the finished file into place: " + ec.message());
  }
}

void WriteTextAtomically(const std::string& path, const std::string& text) {
  WriteAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw Error(path + ": cannot open for writing");
    out << text;
    out.close();
    if (!out) throw Error(path + ": write failed (disk full?)");
  });
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open for reading (missing or unreadable)");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string ResolveDataPath(const std::string& path) {
  if (fs::path(path).is_absolute() || fs::exists(path)) return path;
  const fs::path in_source = fs::path(MIMICPOOL_SOURCE_DIR) / path;
  if (fs::exists(in_source)) return in_source.string();
  return path;  // let the caller report it missing under the name the user gave
}

std::string ResolveRelative(const std::string& base_dir, const std::string& path) {
  if (fs::path(path).is_absolute()) return path;
  const std::string beside = (fs::path(base_dir) / path).lexically_normal().string();
  if (fs::exists(beside)) return beside;
  const std::string data = ResolveDataPath(path);
  return fs::exists(data) ? data : beside;
}

std::string ExpandEnvironment(const std::string& text, const std::string& what) {
  std::string out;
  size_t i = 0;
  while (i < text.size()) {
    const size_t start = text.find("${", i);
    if (start == std::string::npos) {
      out += text.substr(i);
      break;
    }
    const size_t end = text.find('}', start);
    if (end == std::string::npos) throw Error(what + ": unterminated ${ in \"" + text + "\"");
    out += text.substr(i, start - i);
    const std::string name = text.substr(start + 2, end - start - 2);
    const char* v = std::getenv(name.c_str());
    if (!v) throw Error(what + ": environment variable " + name + " is not set (used in \"" + text + "\")");
    out += v;
    i = end + 1;
  }
  return out;
}

std::string ReferenceDir() {
  const char* v = std::getenv("MIMICPOOL_REFERENCE");
  return v ? std::string(v) : std::string();
}

}  // namespace mimicpool
