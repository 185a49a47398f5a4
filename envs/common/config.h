// TOML configuration with command-line overrides and strict key checking.
//
// A file may start with `base = "other.toml"` (relative to itself): the base is read first and this
// file's values are merged over it, so a variant config lists only what differs.
// A Config owns one parsed TOML document. Sections hand out typed values; every key that is read
// is marked as used, and CheckAllUsed() rejects whatever is left (a misspelt key is an error, not a
// silently ignored setting). Defaults given to Get*() are written back into the document, so Dump()
// shows the fully resolved configuration of a run.
#pragma once

#include <memory>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "envs/common/error.h"

namespace toml {
inline namespace v3 {
class table;
}
}  // namespace toml

namespace mimicpool {

class ConfigSection;

// The names of an enum setting's values, its one table: parsing, errors and anything that prints a value
// read it. `names` pairs each value with its name in the config files (and run directories).
template <class E>
struct EnumNames {
  std::vector<std::pair<E, const char*>> names;
  const char* Name(E e) const {
    for (const auto& [v, n] : names)
      if (v == e) return n;
    return "?";
  }
  bool Find(const std::string& name, E* e) const {
    for (const auto& [v, n] : names)
      if (name == n) {
        *e = v;
        return true;
      }
    return false;
  }
  // "\"a\", \"b\" or \"c\"", for "expected ..." in errors.
  std::string List() const {
    std::string s;
    for (size_t k = 0; k < names.size(); ++k)
      s += (k == 0 ? "" : k + 1 == names.size() ? " or " : ", ") + std::string("\"") + names[k].second + "\"";
    return s;
  }
};

class Config {
 public:
  // Parses a TOML file; errors name the file, line and column.
  static Config Load(const std::string& path);
  // Parses TOML text; `name` stands for the file in error messages.
  static Config FromString(const std::string& text, const std::string& name);

  // Applies "dotted.key=value" (value in TOML syntax; a bare word is taken as a string).
  void ApplyOverride(const std::string& assignment);
  void ApplyOverrides(const std::vector<std::string>& assignments);

  // Replaces the top-level table `name` with `from`'s (copied; absent in `from`: an Error naming its source).
  void ReplaceSection(const std::string& name, const Config& from);

  ConfigSection Root() const;
  ConfigSection Section(const std::string& name) const;
  bool HasSection(const std::string& name) const;

  // Throws an Error listing every key that no part of the program read, except those of
  // `other_sections` (read by another command that shares the file).
  void CheckAllUsed(const std::vector<std::string>& other_sections = {}) const;
  // The whole document as TOML text.
  std::string Dump() const;
  // The file it came from (or the name given to FromString).
  const std::string& source() const { return state_->source; }
  // Directory of the source file, for resolving relative paths written in it.
  std::string SourceDir() const;

 private:
  struct State {
    std::string source;
    std::shared_ptr<toml::table> table;
    std::set<std::string> used;
  };
  std::shared_ptr<State> state_;
  friend class ConfigSection;
};

// A view of one table of a Config. Cheap to copy; shares the Config's state.
class ConfigSection {
 public:
  bool Has(const std::string& key) const;
  double GetDouble(const std::string& key) const;
  double GetDouble(const std::string& key, double fallback) const;
  int GetInt(const std::string& key) const;
  int GetInt(const std::string& key, int fallback) const;
  bool GetBool(const std::string& key) const;
  bool GetBool(const std::string& key, bool fallback) const;
  std::string GetString(const std::string& key) const;
  std::string GetString(const std::string& key, const std::string& fallback) const;
  // Arrays of numbers; `expected_size` >= 0 is checked, with `what` explaining the size in the error.
  std::vector<double> GetDoubles(const std::string& key, int expected_size = -1,
                                 const std::string& what = "") const;
  std::vector<double> GetDoubles(const std::string& key, const std::vector<double>& fallback) const;
  std::vector<int> GetInts(const std::string& key) const;
  // Whole numbers >= 1 (sizes, step offsets); `what` names them in the error.
  std::vector<int> GetPositiveInts(const std::string& key, const std::vector<int>& fallback,
                                   const std::string& what) const;
  std::vector<std::string> GetStrings(const std::string& key) const;
  // An enum setting, written as one of `names`' names; anything else is an error naming the key, the names
  // and what was given.
  template <class E>
  E GetEnum(const std::string& key, E fallback, const EnumNames<E>& names) const;
  // A sub-table; created empty when absent so that defaults can be recorded into it.
  ConfigSection Sub(const std::string& name) const;
  bool HasSub(const std::string& name) const;
  // Names of the sub-tables of this section (sorted), e.g. the entries of `[targets.<name>]`.
  std::vector<std::string> SubNames() const;
  // Names of the plain values (not sub-tables) of this section (sorted).
  std::vector<std::string> Keys() const;
  // "file: section.key" for error messages.
  std::string Where(const std::string& key) const;
  const std::string& path() const { return path_; }
  const Config& config() const { return config_; }

 private:
  ConfigSection(Config config, toml::table* table, std::string path)
      : config_(std::move(config)), table_(table), path_(std::move(path)) {}
  std::string FullKey(const std::string& key) const;
  void MarkUsed(const std::string& key) const;
  Config config_;
  toml::table* table_;
  std::string path_;
  friend class Config;
};

// A name of `names` parsed, or an Error: `where` (a file and key, a command option) expected one of them.
template <class E>
E ParseEnum(const EnumNames<E>& names, const std::string& name, const std::string& where) {
  E e;
  if (!names.Find(name, &e)) throw Error(where + ": expected " + names.List() + ", got \"" + name + "\"");
  return e;
}

template <class E>
E ConfigSection::GetEnum(const std::string& key, E fallback, const EnumNames<E>& names) const {
  return ParseEnum(names, GetString(key, names.Name(fallback)), Where(key));
}

}  // namespace mimicpool
