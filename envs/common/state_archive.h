// A byte archive for an env's state: one description of the fields serves saving and loading.
#pragma once

#include <cstdint>
#include <cstring>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "envs/common/error.h"

namespace mimicpool {

// One description of the env's state for both directions: Writing appends the fields to a string,
// reading takes them back in the same order (and checks the lengths).
class StateArchive {
 public:
  explicit StateArchive(std::string* out) : out_(out) {}
  explicit StateArchive(const std::string& in) : in_(&in) {}
  bool reading() const { return in_ != nullptr; }
  template <typename T>
  void Value(T& v) {
    Bytes(&v, sizeof(T));
  }
  void Array(double* v, int n) { Bytes(v, n * sizeof(double)); }
  void Vector(std::vector<double>& v) {
    uint64_t n = v.size();
    Value(n);
    if (reading()) {
      if (n > (1u << 24)) throw Error("env state: corrupt vector size");
      v.resize(n);
    }
    Bytes(v.data(), n * sizeof(double));
  }

 private:
  void Bytes(void* p, size_t n) {
    if (!reading()) {
      out_->append(static_cast<const char*>(p), n);
      return;
    }
    if (pos_ + n > in_->size()) throw Error("env state: truncated");
    std::memcpy(p, in_->data() + pos_, n);
    pos_ += n;
  }
  std::string* out_ = nullptr;
  const std::string* in_ = nullptr;
  size_t pos_ = 0;
};

// An env's whole state: its random engine as text, a newline, then the fields `serialize(ar)` describes.
template <typename F>
std::string SaveEnvState(const std::mt19937_64& rng, F&& serialize) {
  std::ostringstream text;
  text << rng;
  std::string out = text.str() + '\n';
  StateArchive ar(&out);
  serialize(ar);
  return out;
}
template <typename F>
void LoadEnvState(const std::string& state, int env_index, std::mt19937_64* rng, F&& serialize) {
  const size_t newline = state.find('\n');
  if (newline == std::string::npos) throw Error("env " + std::to_string(env_index) + " state: bad RNG state");
  std::istringstream text(state.substr(0, newline));
  text >> *rng;
  if (!text) throw Error("env " + std::to_string(env_index) + " state: bad RNG state");
  const std::string body = state.substr(newline + 1);
  StateArchive ar(body);
  serialize(ar);
}

}  // namespace mimicpool
