// File helpers: atomic writes (temporary file + rename) and locating the project's shipped data.
#pragma once

#include <functional>
#include <string>

namespace mimicpool {

// A temporary path beside `final_path` (same directory, so rename() is atomic).
std::string TempPathFor(const std::string& final_path);

// Runs `write(tmp_path)`, then renames tmp_path to final_path. On any exception the temporary file
// is removed and final_path is left as it was: an interrupted write never leaves a partial output.
void WriteAtomically(const std::string& final_path, const std::function<void(const std::string&)>& write);

// Writes `text` to `path` atomically.
void WriteTextAtomically(const std::string& path, const std::string& text);

// Reads a whole text file; errors name the file.
std::string ReadText(const std::string& path);

// Resolves a path to shipped data (configs/..., envs/assets/...): as given when it exists relative to
// the working directory or is absolute, otherwise relative to the source tree the binary was built from.
std::string ResolveDataPath(const std::string& path);

// Resolves `path` relative to directory `base_dir` unless it is absolute; when nothing exists there,
// falls back to ResolveDataPath(path) (the working directory, then the project's source tree), so a
// config can name shipped files by their project path from wherever it is included.
std::string ResolveRelative(const std::string& base_dir, const std::string& path);

// Replaces ${NAME} with the environment variable NAME; an unset variable is an error naming `what`.
std::string ExpandEnvironment(const std::string& text, const std::string& what);

// Value of MIMICPOOL_REFERENCE (third-party reference files for tests), or "" when unset.
std::string ReferenceDir();

}  // namespace mimicpool
