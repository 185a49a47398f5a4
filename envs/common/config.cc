#include "envs/common/config.h"

#include <toml++/toml.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <sstream>
#include <vector>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace mimicpool {
namespace {

std::string DescribeParseError(const toml::parse_error& e, const std::string& name) {
  std::ostringstream os;
  os << name << ":" << e.source().begin.line << ":" << e.source().begin.column << ": " << e.description();
  return os.str();
}

const char* TypeName(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a number";
    case toml::node_type::boolean: return "a boolean";
    default: return "a date or time";
  }
}

void CollectUnused(const toml::table& t, const std::string& prefix, const std::set<std::string>& used,
                   std::vector<std::string>* out) {
  for (const auto& [k, v] : t) {
    std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const toml::table* sub = v.as_table()) {
      CollectUnused(*sub, key, used, out);
    } else if (!used.count(key)) {
      out->push_back(key);
    }
  }
}

// Writes `over` into `base`: tables merge key by key, anything else replaces.
void MergeInto(toml::table& base, const toml::table& over) {
  for (const auto& [k, v] : over) {
    toml::node* existing = base.get(k.str());
    if (existing && existing->is_table() && v.is_table()) {
      MergeInto(*existing->as_table(), *v.as_table());
    } else {
      base.insert_or_assign(k, v);
    }
  }
}

// `chain`: the files that named this one as their base, first the file loaded.
toml::table ParseWithBase(const std::string& path, std::vector<std::string> chain) {
  const std::string canonical = std::filesystem::weakly_canonical(path).string();
  auto describe = [&] {
    std::string text;
    for (const std::string& c : chain) text += c + " -> ";
    return text + path;
  };
  for (const std::string& c : chain)
    if (std::filesystem::weakly_canonical(c).string() == canonical)
      throw Error(chain.front() + ": 'base' chain is a cycle: " + describe());
  if (chain.size() >= 16) throw Error(chain.front() + ": 'base' chain longer than 16 files: " + describe());
  if (!std::filesystem::exists(path))
    throw Error(chain.empty() ? path + ": config file not found"
                              : chain.back() + ": base: " + path + ": config file not found");
  if (!std::filesystem::is_regular_file(path))
    throw Error(chain.empty() ? path + ": not a config file (a folder?)"
                              : chain.back() + ": base: " + path + ": not a config file (a folder?)");
  toml::table t;
  try {
    t = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw Error(DescribeParseError(e, path));
  }
  const toml::node* base = t.get("base");
  if (!base) return t;
  if (!base->is_string()) throw Error(path + ": base: expected the path of a config file (a string)");
  const std::string base_path = ResolveRelative(std::filesystem::path(path).parent_path().string(),
                                                *base->value<std::string>());
  chain.push_back(path);
  toml::table merged = ParseWithBase(base_path, std::move(chain));
  t.erase("base");
  MergeInto(merged, t);
  return merged;
}

}  // namespace

Config Config::Load(const std::string& path) {
  Config c;
  c.state_ = std::make_shared<State>();
  c.state_->source = path;
  c.state_->table = std::make_shared<toml::table>(ParseWithBase(path, {}));
  return c;
}

Config Config::FromString(const std::string& text, const std::string& name) {
  try {
    Config c;
    c.state_ = std::make_shared<State>();
    c.state_->source = name;
    c.state_->table = std::make_shared<toml::table>(toml::parse(text, name));
    return c;
  } catch (const toml::parse_error& e) {
    throw Error(DescribeParseError(e, name));
  }
}

namespace {

// True for well-formed UTF-8 (TOML text must be): no stray continuation bytes, overlong forms or surrogates.
bool IsUtf8(const std::string& s) {
  size_t i = 0;
  while (i < s.size()) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    int n = c < 0x80 ? 0 : (c >> 5) == 0x6 ? 1 : (c >> 4) == 0xE ? 2 : (c >> 3) == 0x1E ? 3 : -1;
    if (n < 0 || (n > 0 && i + n >= s.size())) return false;
    uint32_t cp = n == 0 ? c : n == 1 ? (c & 0x1F) : n == 2 ? (c & 0x0F) : (c & 0x07);
    for (int k = 1; k <= n; ++k) {
      const unsigned char d = static_cast<unsigned char>(s[i + k]);
      if ((d >> 6) != 0x2) return false;
      cp = (cp << 6) | (d & 0x3F);
    }
    if ((n == 1 && cp < 0x80) || (n == 2 && cp < 0x800) || (n == 3 && (cp < 0x10000 || cp > 0x10FFFF)) ||
        (cp >= 0xD800 && cp <= 0xDFFF))
      return false;
    i += n + 1;
  }
  return true;
}

}  // namespace

void Config::ApplyOverride(const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw Error("override '" + assignment + "': expected KEY=VALUE, for example robot.action_scale=0.25");
  const std::string key = assignment.substr(0, eq);
  const std::string value = assignment.substr(eq + 1);
  if (!IsUtf8(value)) throw Error("override '" + key + "=...': the value is not valid UTF-8 text");
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    parsed = toml::table{{"v", value}};  // a bare word is a string
  }
  // Walk/create the dotted path.
  toml::table* t = state_->table.get();
  std::stringstream ss(key);
  std::string part;
  std::vector<std::string> parts;
  while (std::getline(ss, part, '.')) parts.push_back(part);
  if (key.back() == '.') parts.push_back("");
  for (const std::string& p : parts)
    if (p.empty() ||
        p.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-") != std::string::npos)
      throw Error("override '" + assignment.substr(0, std::min<size_t>(eq, 80)) +
                  "=...': key parts must be letters, digits, '_' or '-' separated by '.', for example "
                  "ppo.num_envs=64");
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    toml::node* n = t->get(parts[i]);
    if (!n) {
      t->insert(parts[i], toml::table{});
      n = t->get(parts[i]);
    }
    if (!n->is_table())
      throw Error("override '" + assignment + "': '" + parts[i] + "' is not a section in " + source());
    t = n->as_table();
  }
  t->insert_or_assign(parts.back(), *parsed.get("v"));
}

void Config::ApplyOverrides(const std::vector<std::string>& assignments) {
  for (const auto& a : assignments) ApplyOverride(a);
}

ConfigSection Config::Root() const { return ConfigSection(*this, state_->table.get(), ""); }

ConfigSection Config::Section(const std::string& name) const { return Root().Sub(name); }

bool Config::HasSection(const std::string& name) const { return Root().HasSub(name); }

void Config::ReplaceSection(const std::string& name, const Config& from) {
  const toml::table* t = (*from.state_->table)[name].as_table();
  if (!t) throw Error(from.source() + ": has no [" + name + "] table");
  state_->table->insert_or_assign(name, *t);
}

void Config::CheckAllUsed(const std::vector<std::string>& other_sections) const {
  std::vector<std::string> all, unused;
  CollectUnused(*state_->table, "", state_->used, &all);
  for (const std::string& key : all) {
    bool other = false;
    for (const std::string& s : other_sections) other = other || key.rfind(s + ".", 0) == 0;
    if (!other) unused.push_back(key);
  }
  if (unused.empty()) return;
  std::string msg = source() + ": unknown key" + (unused.size() > 1 ? "s " : " ");
  for (size_t i = 0; i < unused.size(); ++i) msg += (i ? ", '" : "'") + unused[i] + "'";
  throw Error(msg + " (not a setting of this command; check the spelling)");
}

std::string Config::Dump() const {
  std::ostringstream os;
  os << toml::toml_formatter(*state_->table);
  return os.str();
}

std::string Config::SourceDir() const {
  auto p = std::filesystem::path(state_->source).parent_path();
  return p.empty() ? "." : p.string();
}

// ---- ConfigSection ----

std::string ConfigSection::FullKey(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

std::string ConfigSection::Where(const std::string& key) const {
  return config_.source() + ": " + FullKey(key);
}

void ConfigSection::MarkUsed(const std::string& key) const { config_.state_->used.insert(FullKey(key)); }

bool ConfigSection::Has(const std::string& key) const { return table_->get(key) != nullptr; }

namespace {

template <typename T>
T Required(const ConfigSection& s, toml::table* t, const std::string& key, const char* expected) {
  const toml::node* n = t->get(key);
  if (!n) throw Error(s.Where(key) + ": missing; expected " + expected);
  if constexpr (std::is_same_v<T, double>) {
    if (auto v = n->value<double>()) return *v;  // integers convert too
  } else if constexpr (std::is_same_v<T, int64_t>) {
    if (n->is_integer()) return *n->value<int64_t>();
  } else if constexpr (std::is_same_v<T, bool>) {
    if (n->is_boolean()) return *n->value<bool>();
  } else {
    if (n->is_string()) return *n->value<std::string>();
  }
  throw Error(s.Where(key) + ": expected " + expected + ", got " + TypeName(*n));
}

}  // namespace

double ConfigSection::GetDouble(const std::string& key) const {
  MarkUsed(key);
  return Required<double>(*this, table_, key, "a number");
}
double ConfigSection::GetDouble(const std::string& key, double fallback) const {
  if (!Has(key)) table_->insert(key, fallback);
  return GetDouble(key);
}
int ConfigSection::GetInt(const std::string& key) const {
  MarkUsed(key);
  return static_cast<int>(Required<int64_t>(*this, table_, key, "an integer"));
}
int ConfigSection::GetInt(const std::string& key, int fallback) const {
  if (!Has(key)) table_->insert(key, static_cast<int64_t>(fallback));
  return GetInt(key);
}
bool ConfigSection::GetBool(const std::string& key) const {
  MarkUsed(key);
  return Required<bool>(*this, table_, key, "true or false");
}
bool ConfigSection::GetBool(const std::string& key, bool fallback) const {
  if (!Has(key)) table_->insert(key, fallback);
  return GetBool(key);
}
std::string ConfigSection::GetString(const std::string& key) const {
  MarkUsed(key);
  return Required<std::string>(*this, table_, key, "a string");
}
std::string ConfigSection::GetString(const std::string& key, const std::string& fallback) const {
  if (!Has(key)) table_->insert(key, fallback);
  return GetString(key);
}

std::vector<double> ConfigSection::GetDoubles(const std::string& key, int expected_size,
                                              const std::string& what) const {
  MarkUsed(key);
  const toml::node* n = table_->get(key);
  if (!n) throw Error(Where(key) + ": missing; expected an array of numbers");
  const toml::array* a = n->as_array();
  if (!a) throw Error(Where(key) + ": expected an array of numbers, got " + TypeName(*n));
  std::vector<double> out;
  for (size_t i = 0; i < a->size(); ++i) {
    auto v = (*a)[i].value<double>();
    if (!v)
      throw Error(Where(key) + ": element " + std::to_string(i) + " is " + TypeName((*a)[i]) +
                  ", expected a number");
    out.push_back(*v);
  }
  if (expected_size >= 0 && static_cast<int>(out.size()) != expected_size)
    throw Error(Where(key) + ": expected " + std::to_string(expected_size) + " numbers" +
                (what.empty() ? "" : " (" + what + ")") + ", got " + std::to_string(out.size()));
  return out;
}

std::vector<double> ConfigSection::GetDoubles(const std::string& key,
                                              const std::vector<double>& fallback) const {
  if (!Has(key)) {
    toml::array a;
    for (double v : fallback) a.push_back(v);
    table_->insert(key, a);
  }
  return GetDoubles(key);
}

std::vector<int> ConfigSection::GetPositiveInts(const std::string& key, const std::vector<int>& fallback,
                                                const std::string& what) const {
  if (!Has(key)) {  // recorded as whole numbers, as a user writes them
    toml::array a;
    for (int v : fallback) a.push_back(static_cast<int64_t>(v));
    table_->insert(key, a);
  }
  std::vector<int> out;
  for (double v : GetDoubles(key)) {
    if (v < 1 || v != static_cast<int>(v)) throw Error(Where(key) + ": expected " + what + " (whole numbers >= 1)");
    out.push_back(static_cast<int>(v));
  }
  return out;
}

std::vector<int> ConfigSection::GetInts(const std::string& key) const {
  std::vector<int> out;
  for (double v : GetDoubles(key)) {
    if (v != static_cast<int>(v)) throw Error(Where(key) + ": expected whole numbers");
    out.push_back(static_cast<int>(v));
  }
  return out;
}

std::vector<std::string> ConfigSection::GetStrings(const std::string& key) const {
  MarkUsed(key);
  const toml::node* n = table_->get(key);
  if (!n) throw Error(Where(key) + ": missing; expected an array of strings");
  const toml::array* a = n->as_array();
  if (!a) throw Error(Where(key) + ": expected an array of strings, got " + TypeName(*n));
  std::vector<std::string> out;
  for (size_t i = 0; i < a->size(); ++i) {
    auto v = (*a)[i].value<std::string>();
    if (!v)
      throw Error(Where(key) + ": element " + std::to_string(i) + " is " + TypeName((*a)[i]) +
                  ", expected a string");
    out.push_back(*v);
  }
  return out;
}

bool ConfigSection::HasSub(const std::string& name) const {
  const toml::node* n = table_->get(name);
  return n && n->is_table();
}

std::vector<std::string> ConfigSection::SubNames() const {
  std::vector<std::string> names;
  for (const auto& [key, node] : *table_)
    if (node.is_table()) names.emplace_back(key.str());
  return names;
}

std::vector<std::string> ConfigSection::Keys() const {
  std::vector<std::string> names;
  for (const auto& [key, node] : *table_)
    if (!node.is_table()) names.emplace_back(key.str());
  return names;
}

ConfigSection ConfigSection::Sub(const std::string& name) const {
  toml::node* n = table_->get(name);
  if (!n) {
    table_->insert(name, toml::table{});
    n = table_->get(name);
  }
  if (!n->is_table()) throw Error(Where(name) + ": expected a section (table), got " + TypeName(*n));
  return ConfigSection(config_, n->as_table(), FullKey(name));
}

}  // namespace mimicpool
