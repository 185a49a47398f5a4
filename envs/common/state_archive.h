// A byte archive for an env's state: one description of the fields serves saving and loading.
#pragma once

#include <cstdint>
#include <cstring>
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

}  // namespace mimicpool
